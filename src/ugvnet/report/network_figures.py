"""Figures 7-14 of the paper and the summary figures, from a :class:`CampaignTable`.

* Figs 7-10: average PDR for each spatial distribution, N = 50, 75, 100, 125, protocols
  side by side, 95 % t-intervals over the (s, d) pairs.
* Figs 11-14: the same for end-to-end delay excluding route discovery (ms).
* ``pdr_vs_n`` / ``delay_vs_n``: averages over distributions and pairs against N.
* ``bound_vs_n``: PDR as a fraction of the reachability bound against N.
* ``relative_difference``: LocPred vs AODV in % with 95 % CIs, next to the paper's claims.

Each figure is written as PNG and SVG; the functions return the PNG paths.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ugvnet.report.aggregate import BASELINE, CampaignTable
from ugvnet.report.stats import Estimate

#: The paper's figure numbers by network size.
PDR_FIGURES = {50: 7, 75: 8, 100: 9, 125: 10}
DELAY_FIGURES = {50: 11, 75: 12, 100: 13, 125: 14}

#: The paper's claims for LocPred vs AODV, relative (§5.2.2).
PAPER_PDR_GAIN = 0.08
PAPER_DELAY_GAIN = 0.05

LABELS = {"aodv": "AODV", "locpred": "AODV-LocPred", "locpred-let": "AODV-LocPred-LET"}


def label(protocol: str) -> str:
    return LABELS.get(protocol, protocol)


def _figure(**kwargs) -> Figure:
    """A figure on its own Agg canvas: no pyplot, no global backend switch (notebooks keep
    theirs), nothing to close."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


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


def per_distribution_figure(
    table: CampaignTable, metric: str, size: int, out_dir: Path, stem: str, title: str
) -> Path:
    """Bars per spatial distribution, one bar per protocol, 95 % CI over the pairs."""
    fig = _figure(figsize=(6.4, 3.6))
    ax = fig.subplots()
    dists = np.arange(1, table.distributions + 1)
    width = 0.8 / len(table.protocols)
    for i, protocol in enumerate(table.protocols):
        mean, err = _errors(table.per_distribution(metric, protocol, size))
        offset = (i - (len(table.protocols) - 1) / 2) * width
        ax.bar(
            dists + offset, np.nan_to_num(mean), width, yerr=err, capsize=3, label=label(protocol)
        )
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
    return _save(fig, out_dir, stem)


def versus_n_figure(
    table: CampaignTable, metric: str, out_dir: Path, stem: str, ylabel: str, title: str
) -> Path:
    """Average over distributions and pairs against N, 95 % t-intervals (saved)."""
    return _save(versus_n_plot(table, metric, ylabel, title), out_dir, stem)


def versus_n_plot(table: CampaignTable, metric: str, ylabel: str, title: str) -> Figure:
    """Average of ``metric`` over distributions and pairs against N, 95 % t-intervals."""
    fig = _figure(figsize=(6.4, 3.6))
    ax = fig.subplots()
    sizes = np.asarray(table.sizes, dtype=float)
    # Small horizontal offsets so the protocols' error bars do not hide each other.
    step = 0.012 * (np.ptp(sizes) or sizes[0])
    for i, protocol in enumerate(table.protocols):
        mean, err = _errors([table.mean_ci(metric, protocol, n) for n in table.sizes])
        offset = (i - (len(table.protocols) - 1) / 2) * step
        ax.errorbar(sizes + offset, mean, yerr=err, marker="o", capsize=3, label=label(protocol))
    if metric == "pdr":
        reach = [table.mean_ci("reachable", BASELINE, n).value for n in table.sizes]
        ax.plot(table.sizes, reach, "k--", label="reachability bound")
    ax.set_xticks(table.sizes)
    ax.set_xlabel("number of nodes N")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def relative_figure(table: CampaignTable, out_dir: Path, stem: str = "relative_difference") -> Path:
    """LocPred vs AODV, % change of mean PDR and mean delay per N and overall, with CIs,
    next to the paper's +8 % (PDR) and +5 % (delay)."""
    others = [p for p in table.protocols if p != BASELINE]
    fig = _figure(figsize=(10.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 2)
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
    return _save(fig, out_dir, stem)


def write_network_figures(table: CampaignTable, out_dir: str | Path) -> dict[str, Path]:
    """Every network figure; keys are stable names used by the report."""
    out = Path(out_dir)
    figures: dict[str, Path] = {}
    for size in table.sizes:
        fig_no = PDR_FIGURES.get(size)
        key = f"fig{fig_no:02d}" if fig_no else f"pdr_n{size}"
        ref = f"Fig. {fig_no}: " if fig_no else ""
        figures[key] = per_distribution_figure(
            table, "pdr", size, out, key, f"{ref}average PDR, N = {size} (95 % CI over pairs)"
        )
        fig_no = DELAY_FIGURES.get(size)
        key = f"fig{fig_no:02d}" if fig_no else f"delay_n{size}"
        ref = f"Fig. {fig_no}: " if fig_no else ""
        figures[key] = per_distribution_figure(
            table,
            "delay_ms",
            size,
            out,
            key,
            f"{ref}average E2E delay excl. discovery, N = {size} (95 % CI over pairs)",
        )
    figures["pdr_vs_n"] = versus_n_figure(
        table, "pdr", out, "pdr_vs_n", "average PDR", "PDR against network size"
    )
    figures["delay_vs_n"] = versus_n_figure(
        table,
        "delay_ms",
        out,
        "delay_vs_n",
        "average E2E delay [ms]",
        "E2E delay (excluding discovery) against network size",
    )
    figures["bound_vs_n"] = versus_n_figure(
        table,
        "pdr_of_bound",
        out,
        "bound_vs_n",
        "PDR / reachability bound",
        "PDR as a fraction of the reachability bound",
    )
    if BASELINE in table.protocols and len(table.protocols) > 1:
        figures["relative_difference"] = relative_figure(table, out)
    return figures
