"""`ugvnet emulate`: the routers on real sockets between Linux network namespaces.

Thin: build the same :class:`~ugvnet.netsim.config.SimulationConfig` as ``ugvnet simulate``
(TOML file, then options), run :class:`ugvnet.live.emulate.Emulation`, print the metrics.
``--cleanup`` removes what a killed run left (docs/emulate.md).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import typer

from ugvnet.cli.simulate import _fmt, build_config_dict
from ugvnet.errors import InputError


def _print_summary(m: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(
        f"[bold]ugvnet emulate[/bold]: {m['protocol']}, {m['nodes']} nodes, {m['mobility']}, "
        f"{m['duration_s']:g} s wall clock, seed {m['seed']}, run {m['run_id']}",
        highlight=False,
    )
    live = m["live"]
    table = Table(show_header=False)
    table.add_column("metric", style="bold")
    table.add_column("value", justify="right")
    rows = [
        ("packets sent / received", f"{m['sent']} / {m['received']}"),
        ("PDR", _fmt(m["pdr"])),
        ("reachability bound", _fmt(m["reachable_frac"])),
        ("delay mean (ms), from generation", _fmt(m["delay_ms_mean"], ".2f")),
        ("delay mean (ms), excl. discovery", _fmt(m["delay_ms_mean_excl_discovery"], ".2f")),
        ("delay p95 (ms), excl. discovery", _fmt(m["delay_ms_p95_excl_discovery"], ".2f")),
        ("hops mean / max", f"{_fmt(m['hops_mean'], '.2f')} / {_fmt(m['hops_max'], 'd')}"),
        ("control packets / bytes", f"{m['control_packets']} / {m['control_bytes']}"),
        ("route discoveries", str(m["route_discoveries"])),
        ("drops", ", ".join(f"{k} {v}" for k, v in m["drops"].items() if v) or "none"),
        (
            "timers fired / latest (ms)",
            f"{live['timers_fired']} / {_fmt(live['timer_late_ms_max'], '.2f')}",
        ),
        ("link-set updates", str(live["link_updates"])),
    ]
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)


def _emulation_status(running: list[Any], duration_s: float) -> str:
    """What the progress line says: setting up, the wall-clock seconds emulated, stopping."""
    t0 = running[0].t0_wall if running else None
    if t0 is None:
        return "starting the namespaces and node daemons"
    done = time.time() - t0
    if done < duration_s:
        return f"emulated {done:.0f} of {duration_s:g} s"
    return "stopping the daemons, collecting the metrics"


def register(app: typer.Typer) -> None:
    """Add ``emulate`` to the application."""

    @app.command("emulate")
    def emulate_command(
        nodes: int = typer.Option(None, "--nodes", "-n", help="Number of nodes (namespaces)."),
        protocol: str = typer.Option(None, "--protocol", "-p", help="aodv, locpred, locpred-let."),
        mobility: str = typer.Option(
            None, "--mobility", "-m", help="Mobility: rwp, gauss-markov, static, trace."
        ),
        trace: Path = typer.Option(None, "--trace", help="ns-2 setdest file (--mobility trace)."),
        duration: float = typer.Option(None, "--duration", "-d", help="Wall-clock seconds."),
        seed: int = typer.Option(None, "--seed", "-s", help="Seed of mobility, flows, jitter."),
        flows: list[str] = typer.Option(None, "--flow", help="Flow SRC:DST (repeatable)."),
        range_m: float = typer.Option(None, "--range", help="Radio range in metres (250)."),
        rate: float = typer.Option(None, "--rate", help="CBR packets per second per flow (4)."),
        pcap: Path = typer.Option(None, "--pcap", help="Capture the medium (pcapng) here."),
        config: Path = typer.Option(None, "--config", help="TOML file as for simulate."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
        prefix: str = typer.Option(
            None, "--prefix", help="Run id in the namespace names ugvemu-ID-* (default: pid)."
        ),
        rt_priority: int = typer.Option(
            0, "--rt-priority", help="Run the emulator under SCHED_RR (1-99; 0 off)."
        ),
        link_loss: float = typer.Option(
            0.0, "--link-loss", help="Probability a link loses a frame (0 <= P < 1)."
        ),
        link_delay_ms: float = typer.Option(
            0.0, "--link-delay-ms", help="Delay of every frame on a link, ms (tc netem)."
        ),
        cleanup: bool = typer.Option(
            False, "--cleanup", help="Remove what killed runs left (all dead runs, or --prefix)."
        ),
    ) -> None:
        """Emulate a MANET in network namespaces with real routers and CBR traffic."""
        from ugvnet.config_io import read_toml
        from ugvnet.live.dataplane import missing_privileges
        from ugvnet.live.emulate import (
            Emulation,
            EmulationError,
            default_run_id,
            validate_link_impairments,
            validate_run_id,
        )
        from ugvnet.live.emulate import cleanup as do_cleanup
        from ugvnet.netsim.config import config_from_dict
        from ugvnet.progress import Heartbeat

        missing = missing_privileges()
        if missing is not None:
            sys.stderr.write(f"ugvnet: error: emulate needs {missing}\n")
            raise SystemExit(2)
        if cleanup:
            removed = do_cleanup(validate_run_id(prefix) if prefix is not None else None)
            typer.echo(
                f"removed {len(removed)} namespaces" + (": " + " ".join(removed) if removed else "")
            )
            return
        base = read_toml(config) if config is not None else {}
        data = build_config_dict(
            base,
            nodes=nodes,
            protocol=protocol,
            mobility=mobility,
            duration=duration,
            seed=seed,
            trace=trace,
            range_m=range_m,
            flows=flows,
            rate=rate,
        )
        cfg = config_from_dict(data)
        run_id = validate_run_id(prefix) if prefix is not None else default_run_id()
        if not 0 <= rt_priority <= 99:
            raise InputError("rt-priority", rt_priority, "0 (off) or a priority 1-99")
        validate_link_impairments(link_loss, link_delay_ms)

        def log(line: str) -> None:
            if not as_json:  # with --json nothing is logged
                sys.stderr.write(line + "\n")

        running: list[Emulation] = []
        try:
            with (
                Heartbeat("emulate", lambda: _emulation_status(running, cfg.duration_s)),
                Emulation(
                    cfg,
                    run_id=run_id,
                    pcap=pcap,
                    log=log,
                    realtime_priority=rt_priority,
                    link_loss=link_loss,
                    link_delay_ms=link_delay_ms,
                ) as emu,
            ):
                running.append(emu)
                result = emu.run()
        except EmulationError as exc:
            sys.stderr.write(f"ugvnet: error: {exc} (everything removed)\n")
            raise SystemExit(1) from None
        if as_json:
            typer.echo(json.dumps(result))
        else:
            _print_summary(result)
