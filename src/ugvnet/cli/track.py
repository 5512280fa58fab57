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

DEFAULT_OUT = Path("results/track")


def _verdict(ok: bool) -> str:
    return "[green]pass[/green]" if ok else "[bold red]FAIL[/bold red]"


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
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
    """Every test of every estimator: statistic, bound, verdict."""
    t = Table(title="Performance indices (after the transient)", show_lines=False)
    for col in ("estimator", "test", "statistic", "bound", "verdict", "note"):
        t.add_column(col)
    for name, s in summary["estimators"].items():
        for c in s["zero_mean"]:
            t.add_row(
                name,
                f"zero-mean {c['component']}",
                f"|{_f(c['statistic'], '+.4f')}|",
                f"< {_f(c['bound'], '.4f')}",
                _verdict(c["passed"]),
                f"{_f(c['realization_pass_fraction'], '.0%')} of runs pass alone",
            )
        for c in s["whiteness"]:
            t.add_row(
                name,
                f"whiteness {c['component']}",
                f"{_f(c['fraction_outside'], '.1%')} lags out",
                f"< {_f(c['max_outside_fraction'], '.0%')} (±{_f(c['bound'], '.4f')})",
                _verdict(c["passed"]),
                f"{_f(c['realization_pass_fraction'], '.0%')} of runs pass alone",
            )
        w = s["wssr"]
        t.add_row(
            name,
            f"WSSR (window {w['window_steps']})",
            f"max/thr {_f(w['statistic_max_wssr_over_threshold'], '.3f')}",
            "< 1 (simultaneous 95 %)",
            _verdict(w["passed"]),
            f"{_f(w['fraction_above_pointwise_threshold'], '.0%')} of windows > pointwise thr",
        )
        for key, label in (("nees", "NEES x(k|k)"), ("nis", "NIS")):
            b = s[key]
            t.add_row(
                name,
                label,
                f"mean {_f(b['time_average'], '.2f')} ({_f(b['fraction_outside'], '.0%')} out)",
                f"[{_f(b['lower_median'], '.2f')}, {_f(b['upper_median'], '.2f')}], <= "
                f"{_f(b['max_outside_fraction'], '.0%')} out",
                _verdict(b["passed"]),
                f"expected {_f(b['expected'], '.2f')}; above band {_f(b['fraction_above'], '.0%')}",
            )
    return t


def accuracy_table(summary: dict[str, Any]) -> Table:
    """RMSE after convergence next to sqrt(PCRLB), convergence time, cost."""
    t = Table(title=f"Accuracy after {summary['transient_s']:g} s vs sqrt(PCRLB)")
    for col in (
        "estimator",
        "pos RMSE (m)",
        "sqrt PCRLB",
        "ratio",
        "vel RMSE (m/s)",
        "sqrt PCRLB",
        "ratio",
        "speed conv. (s)",
        "µs/step",
    ):
        t.add_column(col, justify="right")
    for name, s in summary["estimators"].items():
        r, b, q = (
            s["rmse_after_convergence"],
            s["sqrt_pcrlb_after_convergence"],
            s["rmse_over_sqrt_pcrlb"],
        )
        t.add_row(
            name,
            _fmt(r["position_m"]),
            _fmt(b["position_m"]),
            _fmt(q["position"]),
            _fmt(r["velocity_mps"]),
            _fmt(b["velocity_mps"]),
            _fmt(q["velocity"]),
            _fmt(s["speed_convergence_time_s"]),
            _fmt(s["cost_per_step_us"]),
        )
    return t


def claims_table(summary: dict[str, Any]) -> Table:
    """The paper's §5.1 claims and whether they hold here, with the deciding number."""
    t = Table(title="Paper §5.1 claims on this run")
    for col in ("estimator", "claim", "holds", "value", "criterion"):
        t.add_column(col)
    for name, s in summary["estimators"].items():
        for c in s["claims"]:
            holds = "[green]yes[/green]" if c["holds"] else "[bold red]NO[/bold red]"
            t.add_row(name, c["claim"], holds, _fmt(c["value"]), c["criterion"])
    return t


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
    force: bool = typer.Option(
        False, "--force", help="Run even beyond the work budget (docs/budget.md)."
    ),
) -> None:
    """Run the §5.1 tracking study: EKF (and other estimators) on RSSI, every §3.4 index."""
    from ugvnet import budget
    from ugvnet.cli.options import check_output_dir, check_output_file, option_names
    from ugvnet.estimation.config import load_tracking_config
    from ugvnet.estimation.study import (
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
            runs=runs,
            seed=seed,
            duration_s=duration,
            command=command,
            estimators=names,
            particles=particles,
        )
    check_output_dir(out, "--out")
    if save_data is not None:
        check_output_file(save_data, "--save-data")
    estimate = budget.check(
        budget.tracking_estimate(cfg, save_data=save_data is not None), "track", force
    )
    phase = ["starting"]
    with Heartbeat("track", lambda: phase[-1]):
        study = run_tracking_study(cfg, on_phase=phase.append)
        phase.append("writing the figures and summary.json")
        paths = write_tracking_outputs(study, out)
    # A file or pipe gets a fixed, wide layout (rich would use 80 columns).
    console = Console(width=None if sys.stdout.isatty() else 150)
    summary = json_ready(study.summary)
    console.print(
        f"ugvnet track: {cfg.runs} realizations x {cfg.steps} steps (T = {cfg.period_s} s), "
        f"command {cfg.command} to the filter, {cfg.command_process} command process, "
        f"{study.stations.shape[0]} base stations, seed {cfg.seed}"
    )
    console.print(tests_table(summary))
    console.print(accuracy_table(summary))
    console.print(claims_table(summary))
    if save_data is not None:
        console.print(
            f"data (about {budget.human_bytes(estimate.output_bytes)}): "
            f"{save_tracking_data(study, save_data)}"
        )
    console.print(f"figures and summary: {paths['summary'].parent}")


def register(app: typer.Typer) -> None:
    """Add ``track`` to the application."""
    app.command("track")(track)
