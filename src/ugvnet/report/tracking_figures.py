"""Figures of the tracking study (paper Figs. 4-6 and the index plots), PNG and SVG.

Built on :class:`matplotlib.figure.Figure` with the Agg canvas directly: no pyplot, no
global backend state, safe in worker processes. Every figure function takes a
:class:`~ugvnet.estimation.study.TrackingStudy` and returns the figure; the single-track
figures show realization 0 (the paper shows one track), the RMSE and consistency figures use
all realizations.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from ugvnet.estimation.study import TrackingStudy

#: Realization drawn in the single-track figures.
SHOWN_REALIZATION = 0
#: Autocorrelation lags drawn in the whiteness panel (the test itself uses all N-1 lags).
MAX_PLOTTED_LAGS = 200


def _figure(rows: int, height: float = 2.6, width: float = 8.0) -> tuple[Figure, list]:
    fig = Figure(figsize=(width, height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    return fig, axes


def fig4_track(study: TrackingStudy) -> Figure:
    """Fig. 4: true track, estimated tracks x(k|k-1), base stations."""
    r = SHOWN_REALIZATION
    fig, (ax,) = _figure(1, height=6.0, width=7.0)
    ax.plot(study.truth[r, :, 0], study.truth[r, :, 3], "k-", lw=1.6, label="true track")
    for name, o in study.outcomes.items():
        xp = o.result.x_prior[r]
        ax.plot(xp[:, 0], xp[:, 3], lw=0.9, label=f"estimated ({name}, x(k|k-1))")
    ax.plot(*study.truth[r, 0, [0, 3]], "ko", ms=5, label="start")
    ax.plot(study.stations[:, 0], study.stations[:, 1], "r^", ms=9, label="base stations")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"Fig. 4: estimated and true track (realization {r})")
    ax.legend(fontsize=8)
    return fig


def fig5_speed(study: TrackingStudy) -> Figure:
    """Fig. 5: speed (top) and x/y velocity (bottom), true vs estimated x(k|k)."""
    r = SHOWN_REALIZATION
    t0 = np.concatenate([[0.0], study.times_s])
    X = study.truth[r]
    fig, (top, bottom) = _figure(2)
    top.plot(t0, np.hypot(X[:, 1], X[:, 4]), "k-", lw=1.5, label="true speed")
    bottom.plot(t0, X[:, 1], "k-", lw=1.2, label="true vx")
    bottom.plot(t0, X[:, 4], "k--", lw=1.2, label="true vy")
    for name, o in study.outcomes.items():
        xe = o.result.x_post[r]
        top.plot(study.times_s, np.hypot(xe[:, 1], xe[:, 4]), lw=0.9, label=f"{name}")
        bottom.plot(study.times_s, xe[:, 1], lw=0.8, label=f"{name} vx")
        bottom.plot(study.times_s, xe[:, 4], lw=0.8, label=f"{name} vy")
    top.set_ylabel("speed (m/s)")
    top.set_title(f"Fig. 5: speed and velocity (realization {r})")
    bottom.set_ylabel("velocity (m/s)")
    bottom.set_xlabel("time (s)")
    for ax in (top, bottom):
        ax.legend(fontsize=7, ncol=3)
    return fig


def fig6_errors(study: TrackingStudy, name: str) -> Figure:
    """Fig. 6: errors x - x(k|k-1) of position, velocity, acceleration with ±2 sigma."""
    r = SHOWN_REALIZATION
    o = study.outcomes[name]
    err = study.truth[r, 1:] - o.result.x_prior[r]
    sd = np.sqrt(np.diagonal(o.result.P_prior[r], axis1=-2, axis2=-1))
    fig, axes = _figure(3)
    t = study.times_s
    for ax, (ix, iy), label in zip(
        axes,
        ((0, 3), (1, 4), (2, 5)),
        ("position (m)", "velocity (m/s)", "accel. (m/s²)"),
        strict=True,
    ):
        ax.plot(t, err[:, ix], lw=0.8, label="x error")
        ax.plot(t, err[:, iy], lw=0.8, label="y error")
        ax.plot(t, 2 * sd[:, ix], "k--", lw=0.7, label="±2σ (x)")
        ax.plot(t, -2 * sd[:, ix], "k--", lw=0.7)
        ax.plot(t, 2 * sd[:, iy], "k:", lw=0.7, label="±2σ (y)")
        ax.plot(t, -2 * sd[:, iy], "k:", lw=0.7)
        ax.set_ylabel(label)
        ax.legend(fontsize=7, ncol=4)
    axes[0].set_title(f"Fig. 6: estimation errors and two-sigma bounds ({name}, realization {r})")
    axes[-1].set_xlabel("time (s)")
    return fig


def rmse_vs_pcrlb(study: TrackingStudy) -> Figure:
    """Position and velocity RMSE over realizations against both sqrt(PCRLB)s: under the
    estimator's model and (when it differs) under the true model."""
    fig, (pos, vel) = _figure(2)
    t = study.times_s
    bounds = [(study.bound, "k--", "sqrt(PCRLB), estimator's model")]
    if study.true_bound is not study.bound:
        bounds.append((study.true_bound, "k:", "sqrt(PCRLB), true model"))
    for bound, style, text in bounds:
        sd = bound.std("filtered")
        pos.semilogy(t, np.hypot(sd[:, 0], sd[:, 3]), style, lw=1.3, label=text)
        vel.semilogy(t, np.hypot(sd[:, 1], sd[:, 4]), style, lw=1.3, label=text)
    for name, o in study.outcomes.items():
        pos.semilogy(t, o.position_rmse, lw=0.9, label=f"{name} RMSE")
        vel.semilogy(t, o.velocity_rmse, lw=0.9, label=f"{name} RMSE")
    pos.set_ylabel("position (m)")
    vel.set_ylabel("velocity (m/s)")
    vel.set_xlabel("time (s)")
    pos.set_title(f"RMSE over {study.runs} realizations vs sqrt(PCRLB)")
    for ax in (pos, vel):
        ax.axvline(study.config.transient_s, color="0.6", lw=0.7)
        ax.legend(fontsize=8)
    return fig


def consistency(study: TrackingStudy) -> Figure:
    """Realization-averaged NEES and NIS against their two-sided 95 % chi^2 bands."""
    fig, (nees, nis) = _figure(2)
    t = study.times_s[study.transient_index :]
    first = next(iter(study.outcomes.values()))
    for ax, test in ((nees, first.nees), (nis, first.nis)):
        ax.fill_between(t, test.lower, test.upper, color="0.85", label="95 % band")
    for name, o in study.outcomes.items():
        nees.semilogy(t, o.nees.values, lw=0.9, label=name)
        nis.semilogy(t, o.nis.values, lw=0.9, label=name)
    nees.set_ylabel("NEES (x(k|k))")
    nis.set_ylabel("NIS")
    nis.set_xlabel("time (s)")
    nees.set_title("Consistency after the transient: NEES and NIS vs their 95 % bands")
    for ax in (nees, nis):
        ax.legend(fontsize=8)
    return fig


def innovations(study: TrackingStudy, name: str) -> Figure:
    """Standardised innovations (realization 0), the WSSR test and the whiteness test."""
    from ugvnet.estimation.indices import standardized_innovations

    o = study.outcomes[name]
    r = SHOWN_REALIZATION
    k0 = study.transient_index
    t = study.times_s[k0:]
    e = standardized_innovations(o.result.innovations[r, k0:], o.result.S[r, k0:])
    fig, (ax_e, ax_w, ax_r) = _figure(3)
    for i in range(e.shape[-1]):
        ax_e.plot(t, e[:, i], ".", ms=1.5, label=f"station {i + 1}")
    ax_e.axhline(2, color="k", ls="--", lw=0.7)
    ax_e.axhline(-2, color="k", ls="--", lw=0.7)
    ax_e.set_ylabel("ν / sqrt(S)")
    ax_e.set_title(f"Innovation tests ({name}); top: realization {r}")
    ax_e.legend(fontsize=6, ncol=7, markerscale=5)
    w = o.wssr
    tw = t[w.window - 1 :]
    ax_w.plot(tw, w.mean_wssr, lw=0.9, label=f"mean WSSR (window {w.window})")
    ax_w.plot(tw, w.threshold, "k--", lw=0.7, label="95 % pointwise")
    ax_w.plot(tw, w.simultaneous_threshold, "r--", lw=0.7, label="95 % simultaneous")
    ax_w.set_ylabel("WSSR")
    ax_w.legend(fontsize=7)
    lags = np.arange(1, min(o.whiteness.autocorrelation.shape[1], MAX_PLOTTED_LAGS) + 1)
    for i in range(o.whiteness.autocorrelation.shape[0]):
        ax_r.plot(lags, o.whiteness.autocorrelation[i, : lags.size], lw=0.7)
    b = float(np.max(o.whiteness.bound))
    ax_r.axhline(b, color="k", ls="--", lw=0.7, label="±1.96/sqrt(N)")
    ax_r.axhline(-b, color="k", ls="--", lw=0.7)
    ax_r.set_xlabel("lag (steps)")
    ax_r.set_ylabel("normalised autocov.")
    ax_r.legend(fontsize=7)
    return fig


def _save(fig: Figure, stem: Path) -> list[Path]:
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    fig.savefig(paths[0], dpi=120)
    fig.savefig(paths[1])
    return paths


def write_tracking_figures(study: TrackingStudy, out_dir: Path) -> dict[str, list[Path]]:
    """Write every figure as PNG and SVG; returns {figure name: [png, svg]}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs: dict[str, Figure] = {
        "fig4_track": fig4_track(study),
        "fig5_speed": fig5_speed(study),
        "rmse_vs_pcrlb": rmse_vs_pcrlb(study),
        "consistency": consistency(study),
    }
    for name in study.outcomes:
        figs[f"fig6_errors_{name}"] = fig6_errors(study, name)
        figs[f"innovations_{name}"] = innovations(study, name)
    return {key: _save(fig, out / key) for key, fig in figs.items()}


def tracking_captions(study: TrackingStudy) -> dict[str, str]:
    """A caption per figure: what is plotted, over what (realizations, time window)."""
    R = study.runs
    k0_s = study.config.transient_s
    names = ", ".join(study.outcomes)
    one = (
        "the single deterministic track (every realization has the same truth)"
        if not study.summary.get("truth_varies", True)
        else f"realization {SHOWN_REALIZATION} of {R}"
    )
    caps = {
        "fig4_track": f"Fig. 4: true track and the estimated track x(k|k-1) ({names}) for "
        f"{one}, with the base stations (triangles) and the start (dot).",
        "fig5_speed": f"Fig. 5: true and estimated speed (top) and x/y velocity (bottom) "
        f"against time, x(k|k), for {one}.",
        "rmse_vs_pcrlb": f"Position (top) and velocity (bottom) RMSE over {R} realizations "
        "against time, with sqrt(PCRLB) under the estimator's model (dashed) and, when it "
        f"differs, under the true model (dotted); the grey line marks the {k0_s:g} s transient.",
        "consistency": f"Realization-averaged NEES of x(k|k) (top) and NIS (bottom) over {R} "
        f"realizations after the {k0_s:g} s transient, with the pointwise two-sided 95 % chi² "
        "band of the average (grey).",
    }
    for name in study.outcomes:
        caps[f"fig6_errors_{name}"] = (
            f"Fig. 6 ({name}): errors x - x(k|k-1) of position, velocity and acceleration "
            f"against time with ±2 sigma from P(k|k-1), for {one}."
        )
        caps[f"innovations_{name}"] = (
            f"Innovation tests ({name}) after the transient: standardised innovations of "
            f"{one} (top); realization-averaged WSSR over {R} realizations against its "
            "pointwise and simultaneous 95 % thresholds (middle); pooled normalised "
            "autocovariance per station against ±1.96/sqrt(N) (bottom, first lags)."
        )
    return caps


def write_tracking_outputs(study: TrackingStudy, out_dir: str | Path) -> dict[str, Any]:
    """Write the figures (PNG and SVG), ``figures.json`` (file and caption of each figure)
    and ``summary.json`` to ``out_dir``.

    Returns ``{"summary": path, "figures": {figure name: [png path, svg path]}}``.
    """
    from ugvnet.estimation.study import json_ready

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = write_tracking_figures(study, out)
    captions = tracking_captions(study)
    index = {
        key: {"png": paths[0].name, "caption": captions[key]} for key, paths in figures.items()
    }
    (out / "figures.json").write_text(json.dumps(index, indent=2) + "\n")
    summary_path = out / "summary.json"
    text = json.dumps(json_ready(study.summary), indent=2, allow_nan=False)
    summary_path.write_text(text + "\n")
    return {"summary": summary_path, "figures": figures}
