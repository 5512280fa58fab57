"""Figures 7-14 of the paper and the summary figures, from a :class:`CampaignTable`.

* Figs 7-10: average PDR for each spatial distribution, N = 50, 75, 100, 125, protocols
  side by side, 95 % percentile-bootstrap intervals of the mean over the (s, d) pairs (a
  resampled mean of PDRs is a PDR, so the interval stays in [0, 1]; delays stay >= 0).
* Figs 11-14: the same for end-to-end delay excluding route discovery (ms).
* ``pdr_vs_n`` / ``delay_vs_n``: averages over distributions and pairs against N.
* ``bound_vs_n``: PDR as a fraction of the reachability bound against N.
* ``relative_difference``: LocPred vs AODV in % with 95 % CIs, next to the paper's claims.

:func:`network_figures` builds every figure with its caption (what is plotted, over what,
which interval); :func:`write_network_figures` writes each as PNG and SVG. Figures use the
Agg canvas directly: no pyplot, no global backend state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ugvnet.report.aggregate import BASELINE, CampaignTable
from ugvnet.report.stats import Estimate
from ugvnet.report.verdicts import PAPER_DELAY_GAIN, PAPER_PDR_GAIN

#: The paper's figure numbers by network size.
PDR_FIGURES = {50: 7, 75: 8, 100: 9, 125: 10}
DELAY_FIGURES = {50: 11, 75: 12, 100: 13, 125: 14}

#: What the intervals of the per-distribution and against-N figures are.
BOOTSTRAP_NOTE = "95 % percentile-bootstrap interval of the mean"

#: The range of each plotted metric (what its intervals must respect).
METRIC_RANGE = {
    "pdr": (0.0, 1.0),
    "delay_ms": (0.0, float("inf")),
    "pdr_of_bound": (0.0, float("inf")),
    "relative": (-100.0, float("inf")),
}


@dataclass(frozen=True)
class NetworkFigure:
    """A figure, its caption and the metric range its intervals live in."""

    figure: Figure
    caption: str
    metric: str


LABELS = {"aodv": "AODV", "locpred": "AODV-LocPred", "locpred-let": "AODV-LocPred-LET"}


def label(protocol: str) -> str:
    return LABELS.get(protocol, protocol)


def _figure(width: float, height: float, cols: int = 1) -> tuple[Figure, list]:
    fig = Figure(figsize=(width, height), layout="constrained" if cols > 1 else None)
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, cols, i + 1) for i in range(cols)]


def _save(fig: Figure, out_dir: Path, stem: str) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / f"{stem}.png"
    fig.savefig(png, dpi=110, bbox_inches="tight", metadata={"Software": None})
    fig.savefig(out_dir / f"{stem}.svg", bbox_inches="tight", metadata={"Date": None})
    return png


def _errors(estimates: list[Estimate]) -> tuple[np.ndarray, np.ndarray]:
    mean = np.array([e.value for e in estimates])
    lo = np.array([e.value - e.low if np.isfinite(e.low) else 0.0 for e in estimates])
    hi = np.array([e.high - e.value if np.isfinite(e.high) else 0.0 for e in estimates])
    return mean, np.vstack([lo, hi])


def per_distribution_figure(table: CampaignTable, metric: str, size: int, title: str) -> Figure:
    """Bars per spatial distribution, one bar per protocol, bootstrap 95 % CI over the pairs;
    a distribution without data has no bar."""
    fig, (ax,) = _figure(6.4, 3.6)
    dists = np.arange(1, table.distributions + 1)
    width = 0.8 / len(table.protocols)
    for i, protocol in enumerate(table.protocols):
        mean, err = _errors(table.per_distribution(metric, protocol, size))
        offset = (i - (len(table.protocols) - 1) / 2) * width
        ax.bar(dists + offset, mean, width, yerr=err, capsize=3, label=label(protocol))
    ax.set_xticks(dists)
    ax.set_xlabel("spatial distribution")
    ax.set_ylabel("average PDR" if metric == "pdr" else "average E2E delay [ms]")
    if metric == "pdr":
        ax.set_ylim(0, 1.05)
    ax.set_title(title, fontsize=10)
    # Below the axes: inside, the legend hides the bars and their intervals.
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fig.subplots_adjust(bottom=0.28)
    return fig


def versus_n_figure(table: CampaignTable, metric: str, ylabel: str, title: str) -> Figure:
    """Average over distributions and pairs against N, bootstrap 95 % intervals."""
    fig, (ax,) = _figure(6.4, 3.6)
    sizes = np.asarray(table.sizes, dtype=float)
    # Small horizontal offsets so the protocols' error bars do not hide each other.
    step = 0.012 * (np.ptp(sizes) or sizes[0])
    for i, protocol in enumerate(table.protocols):
        mean, err = _errors([table.mean_ci(metric, protocol, n) for n in table.sizes])
        offset = (i - (len(table.protocols) - 1) / 2) * step
        ax.errorbar(sizes + offset, mean, yerr=err, marker="o", capsize=3, label=label(protocol))
    if metric == "pdr":
        ref = table.reach_reference
        reach = [table.mean_ci("reachable", ref, n).value for n in table.sizes]
        shared = table.shared_reachability()
        name = "reachability bound" if shared else f"reachability bound ({label(ref)})"
        ax.plot(table.sizes, reach, "k--", label=name)
    ax.set_xticks(table.sizes)
    ax.set_xlabel("number of nodes N")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def relative_figure(table: CampaignTable) -> Figure:
    """LocPred vs AODV, % change of mean PDR and mean delay per N and overall, with CIs,
    next to the paper's +8 % (PDR) and +5 % (delay)."""
    others = [p for p in table.protocols if p != BASELINE]
    fig, axes = _figure(10.0, 3.8, cols=2)
    groups = [*map(str, table.sizes), "all"]
    x = np.arange(len(groups))
    width = 0.8 / max(len(others), 1)
    for ax, metric, claim, name in (
        (axes[0], "pdr", PAPER_PDR_GAIN, "PDR"),
        (axes[1], "delay_ms", PAPER_DELAY_GAIN, "E2E delay"),
    ):
        for i, protocol in enumerate(others):
            ests = [table.relative(metric, protocol, n) for n in table.sizes]
            ests.append(table.relative(metric, protocol))
            mean, err = _errors(ests)
            offset = (i - (len(others) - 1) / 2) * width
            ax.bar(
                x + offset,
                100 * np.nan_to_num(mean),
                width,
                yerr=100 * err,
                capsize=3,
                label=f"{label(protocol)} vs AODV",
            )
        ax.axhline(100 * claim, color="crimson", ls="--", label=f"paper: {100 * claim:+.0f} %")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(x, groups)
        ax.set_xlabel("number of nodes N")
        ax.set_ylabel(f"relative difference of mean {name} [%]")
        ax.legend(fontsize=7)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(
        "LocPred vs AODV, 95 % CI "
        + ("(paired)" if table.mode == "paired" else "(independent samples)"),
        fontsize=10,
    )
    return fig


def network_figures(table: CampaignTable) -> dict[str, NetworkFigure]:
    """Every network figure with its caption; keys are stable names used by the report."""
    pairs = f"{table.pairs} (s, d) pairs"
    figures: dict[str, NetworkFigure] = {}
    for size in table.sizes:
        for metric, numbers, what in (
            ("pdr", PDR_FIGURES, "average PDR"),
            ("delay_ms", DELAY_FIGURES, "average end-to-end delay excluding route discovery"),
        ):
            fig_no = numbers.get(size)
            key = f"fig{fig_no:02d}" if fig_no else f"{metric.split('_')[0]}_n{size}"
            ref = f"Fig. {fig_no}: " if fig_no else ""
            title = f"{ref}{what}, N = {size}"
            caption = (
                f"{title}, per spatial distribution (1..{table.distributions}), one bar per "
                f"protocol: the mean over the {pairs} of that distribution with its "
                f"{BOOTSTRAP_NOTE} over the pairs"
                + (
                    " (pairs that delivered nothing have no delay and are left out)."
                    if metric == "delay_ms"
                    else "."
                )
            )
            figures[key] = NetworkFigure(
                per_distribution_figure(table, metric, size, title), caption, metric
            )
    every = f"{table.distributions} distributions x {pairs}"
    figures["pdr_vs_n"] = NetworkFigure(
        versus_n_figure(table, "pdr", "average PDR", "PDR against network size"),
        f"Average PDR against N (mean over {every}, {BOOTSTRAP_NOTE}), with the mean "
        "reachability bound (the share of send instants at which the destination was "
        "reachable) as a dashed line.",
        "pdr",
    )
    figures["delay_vs_n"] = NetworkFigure(
        versus_n_figure(
            table,
            "delay_ms",
            "average E2E delay [ms]",
            "E2E delay (excluding discovery) against network size",
        ),
        f"Average end-to-end delay excluding route discovery against N (mean over {every}, "
        f"{BOOTSTRAP_NOTE}).",
        "delay_ms",
    )
    figures["bound_vs_n"] = NetworkFigure(
        versus_n_figure(
            table,
            "pdr_of_bound",
            "PDR / reachability bound",
            "PDR as a fraction of the reachability bound",
        ),
        f"Each run's PDR divided by its reachability bound, averaged over {every} "
        f"({BOOTSTRAP_NOTE}).",
        "pdr_of_bound",
    )
    if BASELINE in table.protocols and len(table.protocols) > 1:
        pairing = "paired" if table.mode == "paired" else "independent samples"
        figures["relative_difference"] = NetworkFigure(
            relative_figure(table),
            "Relative difference mean(LocPred) / mean(AODV) - 1 of PDR (left) and delay "
            f"(right) per N and over all sizes, with the 95 % delta-method interval "
            f"({pairing}); dashed: the paper's +8 % and +5 %.",
            "relative",
        )
    return figures


def write_network_figures(table: CampaignTable, out_dir: str | Path) -> dict[str, tuple[Path, str]]:
    """Write every network figure (PNG + SVG) to ``out_dir``; returns key -> (PNG, caption)."""
    out = Path(out_dir)
    return {
        key: (_save(f.figure, out, key), f.caption) for key, f in network_figures(table).items()
    }
