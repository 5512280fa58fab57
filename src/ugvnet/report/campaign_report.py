"""The network part of the report: claims of §5.2.2 with verdicts, Figs 7-14, tables.

Reads the result store only. Every verdict is computed here from the stored measurements by
the rules and claims of :mod:`ugvnet.report.verdicts`; nothing is written in advance. Runs
made by other code than the running one (another ugvnet version or source fingerprint) are
shown only when the caller kept them (``--reuse-stale``), and are then marked stale.
"""

from __future__ import annotations

import platform
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ugvnet.experiments.code_identity import CodeIdentity, current_code
from ugvnet.experiments.config import CampaignConfig
from ugvnet.experiments.expand import RunSpec, expand
from ugvnet.experiments.store import ResultStore, RunRecord
from ugvnet.report import html as H
from ugvnet.report.aggregate import BASELINE, CampaignTable, build_table
from ugvnet.report.network_figures import label, write_network_figures
from ugvnet.report.stats import Estimate, relative_difference, t_interval
from ugvnet.report.toml_text import to_toml
from ugvnet.report.verdicts import (
    DELAY_CLAIM,
    DELAY_GROWS_CLAIM,
    INCONCLUSIVE,
    PDR_CLAIM,
    ClaimResult,
    NumericClaim,
    numeric_verdict,
)

DASH = "–"


def fmt_pct(est: Estimate) -> str:
    if not np.isfinite(est.value):
        return f"{DASH} (n = {est.n})"
    if not est.finite:
        return f"{100 * est.value:+.1f} % (no interval, n = {est.n})"
    return f"{100 * est.value:+.1f} % [{100 * est.low:+.1f}, {100 * est.high:+.1f}] (n = {est.n})"


def fmt_ci(est: Estimate, digits: int = 3) -> str:
    """Mean with its interval as [low, high] (intervals need not be symmetric)."""
    if not np.isfinite(est.value):
        return DASH
    if not est.finite:
        return f"{est.value:.{digits}f}"
    return f"{est.value:.{digits}f} [{est.low:.{digits}f}, {est.high:.{digits}f}]"


def _band(claim: NumericClaim) -> str:
    return f"band [{100 * claim.band_low:+g}, {100 * claim.band_high:+g}] %"


def network_claims(table: CampaignTable, source: str = "campaign") -> list[ClaimResult]:
    """The §5.2.2 claims evaluated on ``table``."""
    rows: list[ClaimResult] = []
    pairing = "paired" if table.mode == "paired" else "independent samples (paper mode)"
    others = [p for p in table.protocols if p != BASELINE]
    if BASELINE not in table.protocols or not others:
        return [
            ClaimResult(
                "LocPred vs AODV",
                "'the PDR increases by approximately 8 %'; 'approximately 5 % lower' delay "
                "for AODV",
                DASH,
                INCONCLUSIVE,
                "the campaign does not run AODV and a LocPred protocol",
                source,
            )
        ]
    for protocol in others:
        for metric, claim, text, paper in (
            (
                "pdr",
                PDR_CLAIM,
                "mean PDR is about 8 % higher than AODV's",
                "'On average, the PDR increases by approximately 8 %' (§5.2.2): +8 %",
            ),
            (
                "delay_ms",
                DELAY_CLAIM,
                "mean E2E delay (excl. discovery) is about 5 % higher than AODV's",
                "'the AODV-RWP has lower delay costs (approximately 5 % lower)' (§5.2.2): +5 %",
            ),
        ):
            est = table.relative(metric, protocol)
            how = f"relative difference of means, 95 % delta-method CI, {pairing}; {_band(claim)}"
            if metric == "pdr" and table.mode == "paired":
                # The paper's "+8 %" could also mean percentage points: shown, not judged.
                diff = t_interval(table.metric("pdr", protocol) - table.metric("pdr", BASELINE))
                if diff.finite:
                    how += (
                        f"; absolute: {100 * diff.value:+.1f} pp "
                        f"[{100 * diff.low:+.1f}, {100 * diff.high:+.1f}]"
                    )
            rows.append(
                ClaimResult(
                    f"{label(protocol)}: {text}",
                    paper,
                    fmt_pct(est),
                    numeric_verdict(claim, est),
                    how,
                    source,
                )
            )
    # §5.2.2: "as network size increases ... the delay will also increase".
    if len(table.sizes) >= 2:
        small, large = min(table.sizes), max(table.sizes)
        for protocol in table.protocols:
            est = relative_difference(
                table.metric("delay_ms", protocol, large),
                table.metric("delay_ms", protocol, small),
                paired=False,
            )
            rows.append(
                ClaimResult(
                    f"{label(protocol)}: delay increases with network size",
                    "'as network size increases ... the delay will also increase' (§5.2.2)",
                    f"N = {large} vs N = {small}: {fmt_pct(est)}",
                    numeric_verdict(DELAY_GROWS_CLAIM, est),
                    "relative difference of means, independent samples; any increase",
                    source,
                )
            )
    return rows


def claims_table(rows: list[ClaimResult]) -> H.Table:
    """The one claims table: the paper's words and number, ours with its interval."""
    body = [[r.claim, r.paper, r.measured, r.verdict, r.source, r.note] for r in rows]
    classes = [[None, None, None, H.verdict_cell_class(r.verdict), None, None] for r in rows]
    return H.Table(
        ["claim", "the paper", "measured", "verdict", "from", "how it is judged"], body, classes
    )


def _size_tables(table: CampaignTable) -> list[H.Table]:
    header = ["N", *[label(p) for p in table.protocols]]
    note = "mean [95 % percentile-bootstrap interval] over distributions × pairs; – : no data"
    out = []
    for metric, title, digits in (
        ("pdr", "Average PDR", 3),
        ("delay_ms", "Average E2E delay excluding discovery, ms", 1),
        ("pdr_of_bound", "PDR as a fraction of the reachability bound", 3),
    ):
        rows = [
            [n, *[fmt_ci(table.mean_ci(metric, p, n), digits) for p in table.protocols]]
            for n in table.sizes
        ]
        out.append(H.Table(header, rows, title=title, note=note))
    # The reachability bound depends on the motion and the range only: in paired mode every
    # protocol of a cell shares it, so one column says it; paper mode pins LocPred's nodes
    # and a swept range or mobility changes it, so then each series has its own column.
    shared = table.shared_reachability()
    reach_protocols = [table.reach_reference] if shared else table.protocols
    rows = [
        [n, *[fmt_ci(table.mean_ci("reachable", p, n), 3) for p in reach_protocols]]
        for n in table.sizes
    ]
    head = (
        ["N", "all protocols (same motion)"]
        if shared
        else ["N", *[label(p) for p in reach_protocols]]
    )
    out.append(
        H.Table(
            head,
            rows,
            title="Reachability bound (share of send instants the destination was reachable)",
            note=note,
        )
    )
    return out


def _metric_text(m: dict, key: str, digits: int) -> str:
    value = m.get(key)
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return DASH
    if key == "pdr" and m.get("sent") == 0:
        return DASH  # nothing was sent: no PDR
    return f"{value:.{digits}f}"


def _runs_table(runs: list[RunSpec], records: dict[str, RunRecord], code: CodeIdentity) -> H.Table:
    rows, classes = [], []
    for run in runs:
        rec = records.get(run.run_id)
        m = rec.metrics if rec and rec.metrics else {}
        stale = rec is not None and not rec.made_by(code)
        made_by = (
            DASH if rec is None else CodeIdentity(rec.version, rec.code_fingerprint or "?").label()
        )
        rows.append(
            [
                run.n_nodes,
                run.distribution + 1,
                run.pair + 1,
                run.protocol,
                run.source,
                run.destination,
                run.seeds.mobility,
                run.seeds.pair,
                run.seeds.simulation,
                rec.status if rec else "missing",
                _metric_text(m, "pdr", 3),
                _metric_text(m, "delay_ms_mean_excl_discovery", 2),
                DASH if rec is None else f"{rec.duration_s:.2f}",
                made_by + (" (stale)" if stale else ""),
                run.run_id[:12],
            ]
        )
        row_classes: list[str | None] = [None] * 13
        classes.append([*row_classes, "stale" if stale else None, None])
    header = [
        "N",
        "dist",
        "pair",
        "protocol",
        "s",
        "d",
        "mobility seed",
        "pair seed",
        "simulation seed",
        "status",
        "PDR",
        "delay ms",
        "run time s",
        "made by ugvnet (fingerprint)",
        "config hash",
    ]
    return H.Table(header, rows, classes)


def versions() -> dict[str, str]:
    """Versions of the software running now (what produced any run made in this call)."""
    import matplotlib
    import pydantic
    import scipy

    return {
        "ugvnet (running)": current_code().label(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "matplotlib": matplotlib.__version__,
        "pydantic": pydantic.__version__,
        "platform": platform.platform(),
    }


@dataclass
class CampaignReport:
    """What the report of one campaign contains."""

    sections: list[H.Section]
    claims: list[ClaimResult]
    runs: int
    stored: int
    failed: int
    stale: int
    sum_run_time_s: float
    #: "version (fingerprint)" -> number of shown runs it produced.
    produced_by: dict[str, int]


def campaign_report(
    campaign: CampaignConfig,
    out_dir: str | Path,
    runs: list[RunSpec] | None = None,
    fig_dir: str | Path | None = None,
    reuse_stale: bool = False,
) -> CampaignReport:
    """The report sections of a campaign whose results are stored in ``out_dir``.

    Only runs made by the running code are used, unless ``reuse_stale`` (then the others are
    used too and marked stale).
    """
    runs = expand(campaign) if runs is None else runs
    wanted = {r.run_id for r in runs}
    code = current_code()
    with ResultStore.open_existing(out_dir) as store:
        records = {
            r.run_id: r
            for r in store.records(run_ids=wanted, current=None if reuse_stale else code)
        }
    table = build_table(
        list(records.values()),
        campaign.sizes,
        campaign.sweep.distributions,
        campaign.sweep.pairs,
        campaign.series,
        campaign.mode,
        seed=campaign.seed,
    )
    figures = write_network_figures(table, Path(fig_dir or Path(out_dir) / "figures"))
    source = f"campaign {campaign.name} ({campaign.mode} mode, {len(runs)} runs)"
    claims = network_claims(table, source)
    failed = [r for r in records.values() if r.status != "ok"]
    stale = [r for r in records.values() if not r.made_by(code)]
    run_time = sum(r.duration_s for r in records.values())
    produced = Counter(
        CodeIdentity(r.version, r.code_fingerprint or "?").label() for r in records.values()
    )

    def figs(keys: list[str]) -> list[H.Figure]:
        return [H.Figure(*figures[k]) for k in keys if k in figures]

    pdr_keys = [k for k in figures if k.startswith(("fig07", "fig08", "fig09", "fig10", "pdr_n"))]
    delay_keys = [
        k for k in figures if k.startswith(("fig11", "fig12", "fig13", "fig14", "delay_n"))
    ]
    status = [
        H.Paragraph(
            f"{len(records)} of {len(runs)} runs stored, {len(failed)} failed, "
            f"{table.missing} missing. Mode: {campaign.mode}. Sum of run times: "
            f"{run_time:.1f} s."
        )
    ]
    if stale:
        status.append(
            H.Paragraph(
                f"{len(stale)} runs were made by other code than the running ugvnet and were "
                "kept on request (--reuse-stale); they are marked stale in the runs table.",
                note=True,
            )
        )
    sections = [
        H.Section("Network campaign (§5.2)", status, "network-status"),
        H.Section("Figs 7-10: average PDR per spatial distribution", figs(pdr_keys), "pdr"),
        H.Section(
            "Figs 11-14: average end-to-end delay per spatial distribution",
            figs(delay_keys),
            "delay",
        ),
        H.Section(
            "Summary against network size and relative difference",
            [
                *figs(["pdr_vs_n", "delay_vs_n", "bound_vs_n", "relative_difference"]),
                *_size_tables(table),
            ],
            "summary",
        ),
        H.Section(
            "Campaign configuration",
            [H.Pre(to_toml(campaign.file_dict()), title="campaign (TOML)")],
            "config",
        ),
        H.Section(
            "Runs, seeds and run times",
            [
                H.Details(
                    f"{len(runs)} runs (click to expand)", [_runs_table(runs, records, code)]
                ),
                *[
                    H.Details(f"failed run {r.run_id[:12]}", [H.Pre(r.error or "")])
                    for r in failed[:20]
                ],
            ],
            "runs",
        ),
    ]
    return CampaignReport(
        sections,
        claims,
        len(runs),
        len(records),
        len(failed),
        len(stale),
        run_time,
        dict(produced),
    )


def versions_section(
    produced_by: dict[str, dict[str, int]], extra: dict[str, str] | None = None
) -> H.Section:
    """Which code produced the shown results (per part), the running software, run times."""
    made = [
        [part, who, count] for part, counts in produced_by.items() for who, count in counts.items()
    ]
    rows = [[k, v] for k, v in {**versions(), **(extra or {})}.items()]
    return H.Section(
        "Versions and run times",
        [
            H.Table(
                ["results", "produced by ugvnet (source fingerprint)", "runs"],
                made,
                title="Code that produced the results shown",
            ),
            H.Table(["item", "value"], rows, title="Software running this report, and run times"),
        ],
        "versions",
    )


def write_campaign_report(
    campaign: CampaignConfig,
    out_dir: str | Path,
    runs: list[RunSpec] | None = None,
    reuse_stale: bool = False,
) -> Path:
    """Write ``out_dir/index.html`` for one campaign; returns its path."""
    rep = campaign_report(campaign, out_dir, runs, reuse_stale=reuse_stale)
    sections = [
        H.Section("Claims (§5.2.2)", [claims_table(rep.claims)], "network-claims"),
        *rep.sections,
        versions_section(
            {f"campaign {campaign.name}": rep.produced_by},
            {"sum of run times": f"{rep.sum_run_time_s:.1f} s"},
        ),
    ]
    index = Path(out_dir) / "index.html"
    index.write_text(H.render(f"ugvnet campaign '{campaign.name}'", [], sections), encoding="utf-8")
    return index
