"""`ugvnet track`: the §5.1 state-estimation study (Figs. 4-6, the §3.4 indices, PCRLB).

Thin: parse the options, build the :class:`~ugvnet.estimation.config.TrackingConfig` (a TOML
file, then the options given on the command line), call
:func:`~ugvnet.estimation.study.run_tracking_study` and
:func:`~ugvnet.report.tracking_figures.write_tracking_outputs`, print the tables.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from ugvnet.errors import InputError

DEFAULT_OUT = Path("results/track")


def _verdict(ok: bool) -> str:
    return "[green]pass[/green]" if ok else "[bold red]FAIL[/bold red]"


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, str)):
        return str(value)
    return f"{value:.{digits}g}"


def _f(value: float | None, spec: str) -> str:
    """``value`` formatted with ``spec``; "n/a" when a statistic is undefined (None: e.g.
    no measurement survived ``p_miss`` in a window)."""
    return "n/a" if value is None else format(value, spec)


def tests_table(summary: dict[str, Any]) -> Table:
    """Every test of every estimator: the statistic compared, its limit, the pooled verdict
    and the share of realizations that pass alone (the seed-robust verdict)."""
    from ugvnet.report.verdicts import consistency_verdict

    t = Table(title="Performance indices (after the transient)", show_lines=False)
    for col in (
        "estimator",
        "test",
        "statistic",
        "limit",
        "pooled",
        "realizations pass",
        "vs 95 %",
    ):
        t.add_column(col)
    for name, s in summary["estimators"].items():

        def alone(key: str, checks: dict[str, Any] = s["realization_checks"]) -> tuple[str, str]:
            v = consistency_verdict(checks[key]["passed"], checks[key]["runs"])
            share = f"{v.passed}/{v.runs} [{100 * v.low:.0f}, {100 * v.high:.0f}] %"
            if v.verdict == "reproduced":
                return share, "[green]consistent[/green]"
            return share, "[bold red]below[/bold red]"

        zm_share, zm_verdict = alone("zero_mean")
        for c in s["zero_mean"]:
            t.add_row(
                name,
                f"zero-mean {c['component']}",
                f"|{_f(c['statistic'], '+.4f')}|",
                f"< {_f(c['bound'], '.4f')}",
                _verdict(c["passed"]),
                zm_share,
                zm_verdict,
            )
        wh_share, wh_verdict = alone("whiteness")
        for c in s["whiteness"]:
            t.add_row(
                name,
                f"whiteness {c['component']}",
                f"{_f(c['fraction_outside'], '.1%')} of lags outside ±{_f(c['bound'], '.4f')}",
                f"< {_f(c['max_outside_fraction'], '.0%')}",
                _verdict(c["passed"]),
                wh_share,
                wh_verdict,
            )
        w = s["wssr"]
        t.add_row(
            name,
            f"WSSR (window {w['window_steps']})",
            f"max/thr {_f(w['statistic_max_wssr_over_threshold'], '.3f')}",
            "< 1 (simultaneous 95 %)",
            _verdict(w["passed"]),
            *alone("wssr"),
        )
        for key, label in (("nees", "NEES x(k|k)"), ("nis", "NIS")):
            b = s[key]
            t.add_row(
                name,
                label,
                f"{_f(b['fraction_outside'], '.0%')} of steps out (mean "
                f"{_f(b['time_average'], '.2f')}, expected {_f(b['expected'], '.2f')}, "
                f"above {_f(b['fraction_above'], '.0%')})",
                f"<= {_f(b['max_outside_fraction'], '.0%')} out of "
                f"[{_f(b['lower_median'], '.2f')}, {_f(b['upper_median'], '.2f')}]",
                _verdict(b["passed"]),
                *alone(key),
            )
    return t


def accuracy_table(summary: dict[str, Any]) -> Table:
    """RMSE after convergence next to both sqrt(PCRLB)s, convergence time, cost."""
    t = Table(title=f"Accuracy after {summary['transient_s']:g} s vs sqrt(PCRLB)")
    for col in (
        "estimator",
        "pos RMSE (m)",
        "sqrt PCRLB est. model",
        "ratio",
        "sqrt PCRLB true model",
        "ratio",
        "vel RMSE (m/s)",
        "sqrt PCRLB est. model",
        "ratio",
        "speed conv. (s)",
        "µs/step",
    ):
        t.add_column(col, justify="right")
    b = summary["sqrt_pcrlb_after_convergence"]
    for name, s in summary["estimators"].items():
        r, q = s["rmse_after_convergence"], s["rmse_over_sqrt_bound"]
        t.add_row(
            name,
            _fmt(r["position_m"]),
            _fmt(b["estimator_model"]["position_m"]),
            _fmt(q["estimator_model"]["position"]),
            _fmt(b["true_model"]["position_m"]),
            _fmt(q["true_model"]["position"]),
            _fmt(r["velocity_mps"]),
            _fmt(b["estimator_model"]["velocity_mps"]),
            _fmt(q["estimator_model"]["velocity"]),
            _fmt(s["speed_convergence_time_s"]),
            _fmt(s["cost_per_step_us"]),
        )
    return t


def distance_table(summary: dict[str, Any]) -> Table | None:
    """Position RMSE against the bound by distance from the stations (random truth)."""
    rows = summary.get("distance_breakdown")
    if not rows:
        return None
    t = Table(title="Position RMSE vs sqrt(PCRLB, estimator's model) by distance to stations")
    names = list(rows[0]["rmse_position_m"])
    for col in ("median distance (m)", "runs", "sqrt PCRLB (m)", *[f"{n} RMSE" for n in names]):
        t.add_column(col, justify="right")
    for r in rows:
        lo, hi = r["median_distance_m"]
        t.add_row(
            f"{lo:.0f}-{hi:.0f}",
            str(r["runs"]),
            _fmt(r["sqrt_pcrlb_position_m"]),
            *[_fmt(r["rmse_position_m"][n]) for n in names],
        )
    return t


def claims_table(summary: dict[str, Any], preset: str) -> Table:
    """The paper's §5.1 claims judged on this run (criteria: ugvnet.report.verdicts)."""
    from ugvnet.report.verdicts import tracking_claims

    t = Table(title=f"Paper §5.1 claims on this run (preset {preset})")
    for col in ("estimator", "claim", "verdict", "measured", "how it is judged"):
        t.add_column(col)
    for name in summary["estimators"]:
        for c in tracking_claims(summary, preset, name):
            t.add_row(name, c.claim, c.verdict, c.measured, c.note)
    return t


def parse_estimator_params(items: list[str]) -> dict[str, dict[str, Any]]:
    """``["pf.particles=500", "pf.jitter=roughen"]`` -> ``{"pf": {"particles": 500, ...}}``;
    a value is read as a TOML value (number, boolean, quoted string) or else kept as text."""
    import tomllib

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        target, sep, text = item.partition("=")
        name, dot, key = target.strip().partition(".")
        if not (sep and dot and name and key and text.strip()):
            raise InputError("estimator-param", item, "NAME.KEY=VALUE, e.g. pf.particles=500")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out.setdefault(name, {})[key.strip()] = value
    return out


def track(
    runs: int | None = typer.Option(None, "--runs", help="Monte Carlo realizations [100]."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of every random draw [2016]."),
    duration: float | None = typer.Option(None, "--duration", help="Track length, s [300]."),
    command: str | None = typer.Option(
        None, "--command", help="Filter knows the command: known|unknown [known]."
    ),
    config: Path | None = typer.Option(None, "--config", help="TOML file with any parameter."),
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Directory for figures, summary.json."),
    save_data: Path | None = typer.Option(
        None, "--save-data", help="Write truth, measurements, filter outputs to this .npz."
    ),
    estimators: str | None = typer.Option(
        None, "--estimators", help="Comma-separated registered estimators [ekf]."
    ),
    particles: int | None = typer.Option(None, "--particles", help="Particles [1000]."),
    estimator_param: list[str] | None = typer.Option(
        None,
        "--estimator-param",
        help="An estimator's own setting NAME.KEY=VALUE, e.g. pf.particles=500 (repeatable).",
    ),
    preset: str = typer.Option(
        "paper",
        "--preset",
        help="paper: one noise-free §5.1 track, Monte Carlo over the measurement noise; "
        "random-truth: every realization draws its own truth from P(0|0) with sigma_w = 0.5.",
    ),
    store: str = typer.Option(
        "full",
        "--store",
        help="full: keep every filter output of every realization (needed by --save-data); "
        "summary: filter --chunk realizations at a time and keep only the statistics "
        "(same summary, memory bounded by the chunk; docs/tracking.md).",
    ),
    chunk: int | None = typer.Option(
        None, "--chunk", help="Realizations filtered at once with --store summary [250]."
    ),
    force: bool = typer.Option(
        False, "--force", help="Run even beyond the work budget (docs/budget.md)."
    ),
) -> None:
    """Run the §5.1 tracking study: EKF (and other estimators) on RSSI, every §3.4 index."""
    from ugvnet import budget
    from ugvnet.cli.options import (
        check_output_dir,
        check_output_file,
        check_outputs_apart,
        option_names,
    )
    from ugvnet.estimation.config import load_tracking_config
    from ugvnet.estimation.study import (
        DEFAULT_CHUNK,
        STORE_MODES,
        json_ready,
        run_tracking_study,
        save_tracking_data,
    )
    from ugvnet.progress import Heartbeat
    from ugvnet.report.tracking_figures import write_tracking_outputs

    names = None
    if estimators is not None:
        names = [n.strip() for n in estimators.split(",") if n.strip()]
    given = {
        field: option
        for field, option, value in (
            ("runs", "--runs", runs),
            ("seed", "--seed", seed),
            ("duration_s", "--duration", duration),
            ("command", "--command", command),
            ("estimators", "--estimators", names),
            ("particles", "--particles", particles),
        )
        if value is not None
    }
    with option_names(given):
        cfg = load_tracking_config(
            str(config) if config is not None else None,
            estimator_settings=parse_estimator_params(estimator_param or []),
            preset=preset,
            runs=runs,
            seed=seed,
            duration_s=duration,
            command=command,
            estimators=names,
            particles=particles,
        )
    check_output_dir(out, "--out")
    if store not in STORE_MODES:
        raise InputError("--store", store, " or ".join(STORE_MODES))
    if chunk is not None and store != "summary":
        raise InputError("--chunk", chunk, "only with --store summary")
    if chunk is not None and chunk < 1:
        raise InputError("--chunk", chunk, "an integer >= 1 (realizations)")
    chunk = DEFAULT_CHUNK if chunk is None else chunk
    if save_data is not None:
        check_output_file(save_data, "--save-data")
        if store != "full":
            raise InputError("--save-data", str(save_data), "only with --store full")
        check_outputs_apart({"--out": out}, {"--save-data": save_data})
    estimate = budget.check(
        budget.tracking_estimate(cfg, save_data=save_data is not None, store=store, chunk=chunk),
        "track",
        force,
    )
    phase = ["starting"]
    with Heartbeat("track", lambda: phase[-1]):
        study = run_tracking_study(cfg, on_phase=phase.append, store=store, chunk=chunk)
        phase.append("writing the figures and summary.json")
        paths = write_tracking_outputs(study, out)
    # A file or pipe gets a fixed, wide layout (rich would use 80 columns).
    console = Console(width=None if sys.stdout.isatty() else 150)
    summary = json_ready(study.summary)
    console.print(
        f"ugvnet track (preset {preset}, store {store}): {cfg.runs} realizations x "
        f"{cfg.steps} steps "
        f"(T = {cfg.period_s} s), "
        f"command {cfg.command} to the filter, {cfg.command_process} command process, "
        f"{study.stations.shape[0]} base stations, seed {cfg.seed}"
    )
    console.print(tests_table(summary))
    console.print(accuracy_table(summary))
    by_distance = distance_table(summary)
    if by_distance is not None:
        console.print(by_distance)
    console.print(claims_table(summary, preset))
    if save_data is not None:
        console.print(
            f"data (about {budget.human_bytes(estimate.output_bytes)}): "
            f"{save_tracking_data(study, save_data)}"
        )
    console.print(f"figures and summary: {paths['summary'].parent}")


def register(app: typer.Typer) -> None:
    """Add ``track`` to the application."""
    app.command("track")(track)
