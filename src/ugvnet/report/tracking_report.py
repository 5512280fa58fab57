"""The tracking part of the report (§5.1, Figs 4-6), read from a stored study.

The study is run and stored by :mod:`ugvnet.experiments.tracking_run`; this module reads its
folder (``record.json``, ``summary.json``, ``figures.json`` and the PNGs) and turns it into
report sections. The claims and their criteria are in :mod:`ugvnet.report.verdicts`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ugvnet.experiments.code_identity import current_code
from ugvnet.experiments.tracking_run import TrackingRecord, load_record
from ugvnet.report import html as H
from ugvnet.report.toml_text import to_toml
from ugvnet.report.verdicts import (
    ClaimResult,
    consistency_verdict,
    fmt_number,
    tracking_claims,
)

#: The estimator whose claims are the paper's.
PAPER_ESTIMATOR = "ekf"
STATE_LABELS = {
    "x": "x, m",
    "vx": "vx, m/s",
    "ax": "ax, m/s²",
    "y": "y, m",
    "vy": "vy, m/s",
    "ay": "ay, m/s²",
}


@dataclass
class TrackingReport:
    sections: list[H.Section]
    claims: list[ClaimResult]
    record: TrackingRecord
    stale: bool
    summary: dict[str, Any]


#: A bound std below this share of the RMSE is numerically zero (a state the model makes
#: exactly known, e.g. the acceleration of a noise-free truth with a known command): its
#: ratio is meaningless and shown as "–".
ZERO_BOUND_SHARE = 1e-9


def _bound_and_ratio(bound: float, ratio: float, rmse: float) -> tuple[str, str]:
    if bound <= ZERO_BOUND_SHARE * rmse:
        return "≈ 0 (known exactly)", "–"
    return fmt_number(bound), fmt_number(ratio)


def _accuracy_table(summary: dict[str, Any], est: dict[str, Any]) -> H.Table:
    bounds = summary["sqrt_pcrlb_after_convergence"]
    ratios = est["rmse_over_sqrt_bound"]
    rmse = est["rmse_after_convergence"]
    rows = []
    for key, text in (("position", "position, m"), ("velocity", "velocity, m/s")):
        unit_key = "position_m" if key == "position" else "velocity_mps"
        r = rmse[unit_key]
        rows.append(
            [
                text,
                fmt_number(r),
                *_bound_and_ratio(
                    bounds["estimator_model"][unit_key], ratios["estimator_model"][key], r
                ),
                *_bound_and_ratio(bounds["true_model"][unit_key], ratios["true_model"][key], r),
            ]
        )
    for state, text in STATE_LABELS.items():
        r = rmse["per_state"][state]
        rows.append(
            [
                text,
                fmt_number(r),
                *_bound_and_ratio(
                    bounds["estimator_model"]["per_state"][state],
                    ratios["estimator_model"][state],
                    r,
                ),
                *_bound_and_ratio(
                    bounds["true_model"]["per_state"][state], ratios["true_model"][state], r
                ),
            ]
        )
    return H.Table(
        [
            "state",
            "RMSE",
            "sqrt PCRLB, estimator's model",
            "RMSE / bound",
            "sqrt PCRLB, true model",
            "RMSE / bound",
        ],
        rows,
        title=f"RMSE of x(k|k) after the {summary['transient_s']:g} s transient, both bounds",
        note="Estimator's model: the PCRLB with the filter's process noise (sigma_w = 0.5), "
        "'under the assumptions used to derive the estimator' (§3.4). True model: the PCRLB "
        "with the truth's process noise; on the paper preset (noise-free truth) it is far "
        "smaller, since a noise-free velocity can be learnt without limit. Values are "
        "sqrt of the time-averaged MSE after the transient.",
    )


def _tests_table(est: dict[str, Any]) -> H.Table:
    """Each test: the statistic that is compared, the limit it is compared with, the
    pooled result, and the share of realizations that pass on their own."""
    rows, classes = [], []

    def add(test, component, statistic, limit, passed, check=None):
        if check is None:
            share, verdict = "", ""
        else:
            v = consistency_verdict(check["passed"], check["runs"])
            share = (
                f"{v.passed}/{v.runs} = {100 * v.fraction:.0f} % "
                f"[{100 * v.low:.0f}, {100 * v.high:.0f}]"
            )
            verdict = v.verdict
        rows.append(
            [test, component, statistic, limit, "pass" if passed else "fail", share, verdict]
        )
        classes.append([None] * 6 + [H.verdict_cell_class(verdict) or None])

    checks = est["realization_checks"]
    zm = est["zero_mean"]
    for i, c in enumerate(zm):
        add(
            "zero-mean",
            c["component"],
            f"|mean of standardised innovations| = {abs(c['statistic']):.4f}",
            f"< {c['bound']:.4f}",
            c["passed"],
            checks["zero_mean"] if i == 0 else None,
        )
    for i, c in enumerate(est["whiteness"]):
        add(
            "whiteness",
            c["component"],
            f"{100 * c['fraction_outside']:.1f} % of lags outside ±{c['bound']:.4f}",
            f"< {100 * c['max_outside_fraction']:.0f} % of lags",
            c["passed"],
            checks["whiteness"] if i == 0 else None,
        )
    w = est["wssr"]
    add(
        "WSSR",
        f"window {w['window_steps']} steps",
        f"max over windows of mean WSSR / simultaneous threshold = "
        f"{w['statistic_max_wssr_over_threshold']:.3f}",
        "< 1",
        w["passed"],
        checks["wssr"],
    )
    for key, text in (("nees", "NEES of x(k|k)"), ("nis", "NIS")):
        b = est[key]
        add(
            text,
            "realization average",
            f"{100 * b['fraction_outside']:.0f} % of steps outside the band "
            f"(mean {b['time_average']:.2f}, expected {b['expected']:.2f}; "
            f"{100 * b['fraction_above']:.0f} % above, {100 * b['fraction_below']:.0f} % below)",
            f"<= {100 * b['max_outside_fraction']:.0f} % of steps outside the pointwise 95 % "
            f"band [{b['lower_median']:.2f}, {b['upper_median']:.2f}] (median)",
            b["passed"],
            checks[key],
        )
    return H.Table(
        [
            "test",
            "component",
            "statistic compared",
            "limit it is compared with",
            "pooled over realizations",
            "realizations passing alone (Wilson 95 %)",
            "verdict vs nominal 95 %",
        ],
        rows,
        classes,
        title="Consistency tests after the transient (§3.4)",
        note="The pooled tests use all realizations at once and are shown for reference; the "
        "verdict uses the share of realizations that pass on their own (rules in the claims "
        "table), which does not change with the seed. "
        + " ".join(f"{k}: {c['rule']}." for k, c in checks.items()),
    )


def _distance_table(summary: dict[str, Any]) -> H.Table | None:
    rows = summary.get("distance_breakdown")
    if not rows:
        return None
    names = list(rows[0]["rmse_position_m"])
    body = []
    for r in rows:
        lo, hi = r["median_distance_m"]
        body.append(
            [
                f"{lo:.0f}–{hi:.0f}",
                r["runs"],
                fmt_number(r["sqrt_pcrlb_position_m"]),
                *[fmt_number(r["rmse_position_m"][n]) for n in names],
                *[fmt_number(r["rmse_position_m"][n] / r["sqrt_pcrlb_position_m"]) for n in names],
            ]
        )
    return H.Table(
        [
            "median distance to the nearest station, m",
            "realizations",
            "sqrt PCRLB (position, m)",
            *[f"{n} RMSE, m" for n in names],
            *[f"{n} RMSE / bound" for n in names],
        ],
        body,
        title="Where the bound and the filter part ways: position RMSE by distance",
        note="Realizations grouped by the quartiles of their track's median distance to the "
        "nearest station after the transient; each group's bound is the PCRLB of its own "
        "trajectories (the bound is an average of information, which the close passes "
        "dominate).",
    )


def tracking_report(folder: str | Path) -> TrackingReport:
    """The sections and claims of the study stored in ``folder``."""
    folder = Path(folder)
    record = load_record(folder)
    if record is None:
        raise FileNotFoundError(f"no stored tracking study in {folder}")
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    figures = json.loads((folder / "figures.json").read_text(encoding="utf-8"))
    stale = record.code != current_code()
    claims = tracking_claims(summary, record.preset, PAPER_ESTIMATOR)
    est = summary["estimators"].get(PAPER_ESTIMATOR) or next(iter(summary["estimators"].values()))
    intro = [
        H.Paragraph(
            f"Preset {record.preset}: {summary['runs']} realizations × {summary['steps']} steps, "
            f"{len(summary['stations_m'])} base stations, seed {record.config['seed']}; "
            + (
                "one deterministic track, Monte Carlo over the measurement noise only."
                if not summary.get("truth_varies", True)
                else "every realization draws its own truth."
            )
        )
    ]
    if stale:
        intro.append(
            H.Paragraph(
                f"Stale: this study was made by ugvnet {record.code.label()}, not by the "
                "running code; it was kept on request (--reuse-stale).",
                note=True,
            )
        )
    blocks_acc: list[Any] = [_accuracy_table(summary, est)]
    dist = _distance_table(summary)
    if dist is not None:
        blocks_acc.append(dist)
    sections = [
        H.Section("Tracking study (§5.1)", intro, "tracking"),
        H.Section(
            "Figs 4-6: EKF tracking of one UGV",
            [H.Figure(folder / f["png"], f["caption"]) for f in figures.values()],
            "tracking-figures",
        ),
        H.Section("Tracking accuracy against the PCRLB", blocks_acc, "tracking-accuracy"),
        H.Section("Tracking performance indices (§3.4)", [_tests_table(est)], "tracking-indices"),
        H.Section(
            "Tracking configuration",
            [H.Pre(to_toml(record.config), title=f"preset {record.preset} (TOML)")],
            "tracking-config",
        ),
    ]
    return TrackingReport(sections, claims, record, stale, summary)
