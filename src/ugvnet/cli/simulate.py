"""`ugvnet simulate`: one network-simulation run (MANET, CBR/UDP, AODV and friends).

Thin: build a :class:`~ugvnet.netsim.config.SimulationConfig` from an optional TOML file and
the options given on the command line (options override the file), run
:func:`~ugvnet.netsim.simulation.simulate`, print a summary or one JSON object.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import typer

from ugvnet import budget
from ugvnet.config_io import read_toml
from ugvnet.errors import InputError
from ugvnet.progress import Heartbeat

#: Configuration field (dotted) set by each command-line option, so that an error about a
#: value the user typed names the option (``--duration``), not the key (``duration_s``).
OPTION_FIELDS = {
    "nodes": ("--nodes", "nodes"),
    "duration": ("--duration", "duration_s"),
    "seed": ("--seed", "seed"),
    "protocol": ("--protocol", "protocol.name"),
    "mobility": ("--mobility", "mobility.model"),
    "speed": ("--speed", "mobility.params.speed_mps"),
    "pause": ("--pause", "mobility.params.pause_s"),
    "trace": ("--trace", "mobility.params.path"),
    "range_m": ("--range", "channel.range_m"),
    "channel": ("--channel", "channel.model"),
    "k_factor": ("--k-factor", "channel.k_factor"),
    "pairs": ("--pairs", "traffic.pairs"),
    "flows": ("--flow", "traffic.flows"),
    "rate": ("--rate", "traffic.rate_pps"),
    "size": ("--size", "traffic.size_bytes"),
    "mac": ("--mac", "link.mac"),
    "pcap": ("--pcap", "outputs.pcap"),
    "trace_out": ("--trace-out", "outputs.trace_out"),
}


def given_option_fields(options: dict[str, Any]) -> dict[str, str]:
    """``{config field: option}`` for the options in ``options`` that were given."""
    out = {}
    for key, value in options.items():
        if value is not None and key in OPTION_FIELDS:
            option, field = OPTION_FIELDS[key]
            out[field] = option
            if key == "speed":  # gauss-markov takes the speed as its initial speed
                out["mobility.params.initial_speed_mps"] = option
                out["mobility.speed_mps"] = option
                out["mobility.initial_speed_mps"] = option
            if key == "trace":
                out["mobility.path"] = option
    return out


def _parse_flow(text: str) -> dict[str, int]:
    parts = text.replace("-", ":").split(":")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise InputError("flow", text, "SRC:DST with node indices, e.g. 0:7")
    return {"src": int(parts[0]), "dst": int(parts[1])}


def build_config_dict(
    base: dict[str, Any],
    *,
    nodes: int | None = None,
    protocol: str | None = None,
    mobility: str | None = None,
    duration: float | None = None,
    seed: int | None = None,
    speed: float | None = None,
    pause: float | None = None,
    trace: Path | None = None,
    range_m: float | None = None,
    channel: str | None = None,
    k_factor: float | None = None,
    pairs: int | None = None,
    flows: list[str] | None = None,
    rate: float | None = None,
    size: int | None = None,
    collisions: bool | None = None,
    mac: str | None = None,
    data_rate_mbps: float | None = None,
    basic_rate_mbps: float | None = None,
    rts_threshold: int | None = None,
    retry_limit: int | None = None,
    capture_margin_db: float | None = None,
    pcap: Path | None = None,
    trace_out: Path | None = None,
) -> dict[str, Any]:
    """Overlay the command-line options that were given on a configuration dict."""
    data = {key: (dict(val) if isinstance(val, dict) else val) for key, val in base.items()}

    def section(name: str, parent: str | None = None) -> dict[str, Any]:
        """Table ``name`` (of table ``parent``), created if missing."""
        table = data if parent is None else section(parent)
        sec = table.setdefault(name, {})
        if not isinstance(sec, dict):
            raise InputError(name if parent is None else f"{parent}.{name}", sec, "a table")
        return sec

    if nodes is not None:
        data["nodes"] = nodes
    if duration is not None:
        data["duration_s"] = duration
    if seed is not None:
        data["seed"] = seed
    if protocol is not None:
        section("protocol")["name"] = protocol
    mob = section("mobility")
    if mobility is not None and mobility != mob.get("model"):
        mob["model"] = mobility
        mob["params"] = {}
    model = mob.get("model", "rwp")
    params = dict(section("params", "mobility"))
    if speed is not None or pause is not None or trace is not None:
        if not isinstance(model, str):
            raise InputError("mobility.model", model, "a mobility model name")
        params.update(_mobility_options(model, speed, pause, trace))
    if params:
        mob["params"] = params
    ch = section("channel")
    if range_m is not None:
        ch["range_m"] = range_m
    if channel is not None:
        ch["model"] = channel
    if k_factor is not None:
        ch["k_factor"] = k_factor
    tr = section("traffic")
    if pairs is not None:
        tr["pairs"] = pairs
    if flows:
        tr["flows"] = [_parse_flow(f) for f in flows]
    if rate is not None:
        tr["rate_pps"] = rate
    if size is not None:
        tr["size_bytes"] = size
    if collisions is not None:
        section("link")["collisions"] = collisions
    if mac is not None:
        section("link")["mac"] = mac
    dcf_options = {
        "data_rate_bps": None if data_rate_mbps is None else data_rate_mbps * 1e6,
        "basic_rate_bps": None if basic_rate_mbps is None else basic_rate_mbps * 1e6,
        "rts_threshold_bytes": rts_threshold,
        "short_retry_limit": retry_limit,
    }
    if any(v is not None for v in dcf_options.values()):
        link = section("link")
        dcf = dict(section("dcf", "link"))
        dcf.update({k: v for k, v in dcf_options.items() if v is not None})
        link["dcf"] = dcf
    if capture_margin_db is not None:
        link = section("link")
        link["phy"] = dict(section("phy", "link")) | {"capture_margin_db": capture_margin_db}
    out = section("outputs")
    if pcap is not None:
        out["pcap"] = str(pcap)
    if trace_out is not None:
        out["trace_out"] = str(trace_out)
    return data


def _mobility_options(
    model: str, speed: float | None, pause: float | None, trace: Path | None
) -> dict[str, Any]:
    """The model's own parameters that ``--speed``, ``--pause`` and ``--trace`` set; each is
    refused for a model without such a parameter (the mobility registry knows which)."""
    from ugvnet.mobility import registry

    out: dict[str, Any] = {}
    given = {"speed": speed, "pause": pause, "trace": None if trace is None else str(trace)}
    for option, value in given.items():
        if value is None:
            continue
        param = _option_parameter(model, option)
        if param is None:
            models = [m for m in registry.available() if _option_parameter(m, option)]
            raise InputError(option, value, "only with --mobility " + " or ".join(models))
        out[param] = value
    return out


def _option_parameter(model: str, option: str) -> str | None:
    """The parameter of mobility ``model`` that command-line ``--<option>`` sets, if any."""
    from ugvnet.mobility import registry

    if option == "speed":
        return registry.speed_parameter(model)
    param = {"pause": "pause_s", "trace": "path"}[option]
    return param if param in registry.parameters(model) else None


def _fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def _print_summary(m: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(
        f"[bold]ugvnet simulate[/bold]: {m['protocol']}, {m['nodes']} nodes, {m['mobility']}, "
        f"{m['channel']}, {m['duration_s']:g} s, seed {m['seed']}",
        highlight=False,
    )
    table = Table(show_header=False)
    table.add_column("metric", style="bold")
    table.add_column("value", justify="right")
    reach = m["reachable_frac"]
    rows = [
        ("packets sent / received", f"{m['sent']} / {m['received']}"),
        ("PDR", _fmt(m["pdr"])),
        ("reachability bound (a journey exists)", _fmt(reach)),
        ("reachable at the send instant", _fmt(m.get("reachable_instant_frac"))),
        ("PDR / bound", _fmt(m["pdr_of_reachable_bound"])),
        ("delay mean (ms), from generation", _fmt(m["delay_ms_mean"], ".2f")),
        ("delay mean (ms), excl. discovery", _fmt(m["delay_ms_mean_excl_discovery"], ".2f")),
        ("delay p95 (ms), excl. discovery", _fmt(m["delay_ms_p95_excl_discovery"], ".2f")),
        ("hops mean / max", f"{_fmt(m['hops_mean'], '.2f')} / {_fmt(m['hops_max'], 'd')}"),
        ("control packets / bytes", f"{m['control_packets']} / {m['control_bytes']}"),
        ("control packets per delivered", _fmt(m["overhead_per_delivered"], ".1f")),
        ("route discoveries", str(m["route_discoveries"])),
        (
            "drops",
            ", ".join(f"{k} {v}" for k, v in m["drops"].items() if v) or "none",
        ),
        ("events / wall time", f"{m['events']} / {m['wall_s']:.2f} s"),
    ]
    rows += _protocol_rows(m)
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)


def _ratio(num: float, den: float) -> str:
    return _fmt(num / den, ".2f") if den else "-"


def _protocol_rows(m: dict[str, Any]) -> list[tuple[str, str]]:
    """Rows for the counters that only some protocols and services report (LocPred)."""
    r = m.get("router", {})
    rows: list[tuple[str, str]] = []
    if "contacts_ended" in r:
        rows.append(
            (
                "contact time (Hello samples): ended contacts / links used",
                f"{_ratio(r['contact_samples_ended_total'], r['contacts_ended'])} / "
                f"{_ratio(r.get('data_tx_contact_total', 0), r.get('data_tx_contact_count', 0))}",
            )
        )
    if "local_forwards" in r:
        rows.append(
            (
                "local forwards / fallbacks to discovery",
                f"{r['local_forwards']} / {r.get('local_forward_fallbacks', 0)}",
            )
        )
    if "discoveries_avoided" in r:
        rows.append(("discoveries avoided", str(r["discoveries_avoided"])))
    err = m.get("services", {}).get("localization", {}).get("link_lifetime_error_s")
    if err and err.get("count"):
        rows.append(
            (
                "link-lifetime prediction error (s), mean ± sd",
                f"{err['mean']:+.2f} ± {err['std']:.2f} (n={err['count']})",
            )
        )
    return rows


def _mac_help() -> str:
    from ugvnet.netsim.mac_registry import available

    return f"Link layer: {', '.join(available())} (default ideal; none = ideal, deprecated)."


def register(app: typer.Typer) -> None:
    """Add ``simulate`` to the application."""
    from ugvnet.plugins import CHANNELS, MOBILITY, PROTOCOLS, names

    @app.command("simulate")
    def simulate_command(
        nodes: int = typer.Option(None, "--nodes", "-n", help="Number of nodes (default 50)."),
        protocol: str = typer.Option(
            None,
            "--protocol",
            "-p",
            help=f"Protocol: {names(PROTOCOLS)}; several (a,b) run paired.",
        ),
        mobility: str = typer.Option(
            None, "--mobility", "-m", help=f"Mobility: {names(MOBILITY)} (rwp)."
        ),
        duration: float = typer.Option(None, "--duration", "-d", help="Simulated seconds (200)."),
        seed: int = typer.Option(None, "--seed", "-s", help="Seed of every random stream (1)."),
        speed: float = typer.Option(None, "--speed", help="Node speed in m/s (45)."),
        pause: float = typer.Option(None, "--pause", help="RWP pause at waypoints, s (0)."),
        trace: Path = typer.Option(None, "--trace", help="ns-2 setdest file (--mobility trace)."),
        range_m: float = typer.Option(None, "--range", help="Radio range in metres (250)."),
        channel: str = typer.Option(None, "--channel", help=f"{names(CHANNELS)} (unit-disk)."),
        k_factor: float = typer.Option(None, "--k-factor", help="Rician K (linear; 0 Rayleigh)."),
        pairs: int = typer.Option(None, "--pairs", help="Random (src, dst) flows (1)."),
        flows: list[str] = typer.Option(None, "--flow", help="Flow SRC:DST (repeatable)."),
        rate: float = typer.Option(None, "--rate", help="CBR packets per second per flow (4)."),
        size: int = typer.Option(None, "--size", help="CBR payload bytes (512)."),
        collisions: bool = typer.Option(
            None, "--collisions/--no-collisions", help="Overlapping receptions are lost."
        ),
        mac: str = typer.Option(None, "--mac", help=_mac_help()),
        data_rate_mbps: float = typer.Option(
            None, "--data-rate", help="dcf: unicast data rate in Mb/s (1, 2, 5.5, 11; 11)."
        ),
        basic_rate_mbps: float = typer.Option(
            None, "--basic-rate", help="dcf: broadcast/ACK/RTS/CTS rate in Mb/s (1)."
        ),
        rts_threshold: int = typer.Option(
            None, "--rts-threshold", help="dcf: RTS/CTS for MPDUs above this many bytes (off)."
        ),
        retry_limit: int = typer.Option(
            None, "--retry-limit", help="dcf: dot11ShortRetryLimit, attempts per frame (7)."
        ),
        capture_margin_db: float = typer.Option(
            None, "--capture-margin", help="dcf: frame capture margin in dB (off)."
        ),
        pcap: Path = typer.Option(None, "--pcap", help="Write every frame to this pcap file."),
        trace_out: Path = typer.Option(
            None, "--trace-out", help="Write the node motion as an ns-2 setdest trace."
        ),
        html: Path = typer.Option(None, "--html", help="Write the animated run view (HTML)."),
        save_run: Path = typer.Option(
            None, "--save-run", help="Save the run for 'ugvnet view' (gzip JSON)."
        ),
        snapshot: str = typer.Option(
            None, "--snapshot", help="Times (s), comma-separated, for PNG/SVG snapshots."
        ),
        out: Path = typer.Option(None, "--out", help="Directory for the snapshots."),
        config: Path = typer.Option(None, "--config", help="TOML file (options override it)."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
        force: bool = typer.Option(
            False, "--force", help="Run even beyond the work budget (docs/budget.md)."
        ),
    ) -> None:
        """Simulate a MANET run and report PDR, delay, overhead and the reachability bound."""
        from ugvnet.cli.options import check_output_file, option_names
        from ugvnet.netsim.config import config_from_dict
        from ugvnet.netsim.simulation import simulate

        base = read_toml(config, field="--config") if config is not None else {}
        options: dict[str, Any] = dict(
            nodes=nodes,
            protocol=protocol,
            mobility=mobility,
            duration=duration,
            seed=seed,
            speed=speed,
            pause=pause,
            trace=trace,
            range_m=range_m,
            channel=channel,
            k_factor=k_factor,
            pairs=pairs,
            flows=flows or None,
            rate=rate,
            size=size,
            collisions=collisions,
            mac=mac,
            data_rate_mbps=data_rate_mbps,
            basic_rate_mbps=basic_rate_mbps,
            rts_threshold=rts_threshold,
            retry_limit=retry_limit,
            capture_margin_db=capture_margin_db,
            pcap=pcap,
            trace_out=trace_out,
        )
        names = [name.strip() for name in (protocol or "").split(",") if name.strip()]
        # Errors about a value typed on the command line name its option, also when they
        # surface while the run is built (a trace file that cannot be read).
        with option_names(given_option_fields(options)):
            data = build_config_dict(base, **options)
            view = _ViewRequest(html, save_run, snapshot, out)
            if len(names) > 1:
                _run_paired(data, names, as_json, view, force)
                return
            cfg = config_from_dict(data)
            view.check(cfg.duration_s)
            budget.check(budget.simulation_estimate(cfg), "simulate", force)
            for key, path in (("pcap", cfg.outputs.pcap), ("trace_out", cfg.outputs.trace_out)):
                if path is not None:
                    check_output_file(Path(path), f"outputs.{key}")
            view.check_apart(
                {
                    "--pcap" if pcap is not None else "outputs.pcap": cfg.outputs.pcap,
                    "--trace-out" if trace_out is not None else "outputs.trace_out": (
                        cfg.outputs.trace_out
                    ),
                }
            )
            recorder = view.recorder()
            clock: list = []
            with Heartbeat(
                "simulate",
                lambda: (
                    f"simulated {clock[0].now:.1f} of {cfg.duration_s:g} s"
                    if clock
                    else "building the motion"
                ),
            ):
                result = simulate(cfg, recorder=recorder, on_kernel=clock.append)
            view.write([(result, recorder)])
        if as_json:
            typer.echo(json.dumps(result.metrics))
        else:
            _print_summary(result.metrics)


class _ViewRequest:
    """The view outputs asked for (--html, --save-run, --snapshot/--out) of one command."""

    def __init__(
        self, html: Path | None, save_run: Path | None, snapshot: str | None, out: Path | None
    ) -> None:
        self.html, self.save_run, self.snapshot, self.out = html, save_run, snapshot, out
        self.wanted = any(v is not None for v in (html, save_run, snapshot, out))

    def check(self, duration_s: float) -> None:
        """Refuse bad snapshot options and output paths that cannot be written before the
        run, not after it (:class:`InputError`)."""
        from ugvnet.cli.options import check_output_dir, check_output_file
        from ugvnet.cli.view import check_snapshot_options

        for t in check_snapshot_options(self.snapshot, self.out):
            if not 0.0 <= t <= duration_s:
                raise InputError("snapshot", t, f"times in [0, {duration_s:g}] s (the duration)")
        for option, path in (("--html", self.html), ("--save-run", self.save_run)):
            if path is not None:
                check_output_file(path, option)
        if self.out is not None:
            check_output_dir(self.out, "--out")

    def check_apart(self, other_files: Mapping[str, str | Path | None] | None = None) -> None:
        """Refuse outputs of this run that share a path (:func:`check_outputs_apart`);
        ``other_files``: the run's other output files by the name the user gave them."""
        from ugvnet.cli.options import check_outputs_apart

        files = {k: None if v is None else Path(v) for k, v in (other_files or {}).items()}
        files |= {"--html": self.html, "--save-run": self.save_run}
        check_outputs_apart({"--out": self.out}, files)

    def recorder(self) -> Any:
        from ugvnet.netsim.runlog import RunRecorder

        return RunRecorder() if self.wanted else None

    def write(self, results: list[tuple[Any, Any]]) -> None:
        if not self.wanted:
            return
        from ugvnet.cli.view import write_view_outputs
        from ugvnet.netsim.runlog import saved_run

        runs = [saved_run(result, recorder) for result, recorder in results]
        if self.save_run is not None:
            from ugvnet.view.runfile import save_run

            save_run(self.save_run, runs)
        write_view_outputs(runs, self.html, self.snapshot, self.out)


def _run_paired(
    data: dict[str, Any],
    names: list[str],
    as_json: bool,
    view: _ViewRequest | None = None,
    force: bool = False,
) -> None:
    """Run several protocols on the same motion, flows and seeds; print them side by side."""
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import build_mobility, random_streams, simulate

    if len(set(names)) != len(names):
        raise InputError("protocol", ",".join(names), "distinct protocol names")
    outputs = data.get("outputs", {})
    for key in ("pcap", "trace_out"):
        if isinstance(outputs, dict) and outputs.get(key) is not None:
            raise InputError(key.replace("_", "-"), str(outputs[key]), "one protocol at a time")
    configs = [
        config_from_dict({**data, "protocol": {**_protocol_table(data), "name": n}}) for n in names
    ]
    for cfg in configs:
        budget.check(budget.simulation_estimate(cfg), "simulate", force)
    # One motion for all: the same seed already gives every protocol the same mobility,
    # traffic pairs and jitter streams; building it once also saves the work.
    mobility = build_mobility(configs[0], random_streams(configs[0].seed)["mobility"])
    view = view or _ViewRequest(None, None, None, None)
    view.check(configs[0].duration_s)
    view.check_apart()
    results = []
    for cfg in configs:
        recorder = view.recorder()
        results.append((simulate(cfg, mobility=mobility, recorder=recorder), recorder))
    view.write(results)
    runs = {r.config.protocol.name: r.metrics for r, _ in results}
    if as_json:
        typer.echo(json.dumps({"paired": True, "protocols": names, "runs": runs}))
        return
    _print_side_by_side(runs)


def _protocol_table(data: dict[str, Any]) -> dict[str, Any]:
    table = data.get("protocol", {})
    return dict(table) if isinstance(table, dict) else {}


def _print_side_by_side(runs: dict[str, dict[str, Any]]) -> None:
    from rich.console import Console
    from rich.table import Table

    first = next(iter(runs.values()))
    console = Console()
    console.print(
        f"[bold]ugvnet simulate[/bold] (paired: same motion, flows and seeds): {first['nodes']} "
        f"nodes, {first['mobility']}, {first['channel']}, {first['duration_s']:g} s, "
        f"seed {first['seed']}",
        highlight=False,
    )
    table = Table()
    table.add_column("metric", style="bold")
    for name in runs:
        table.add_column(name, justify="right")
    rows = [
        ("packets sent / received", lambda m: f"{m['sent']} / {m['received']}"),
        ("PDR", lambda m: _fmt(m["pdr"])),
        ("reachability bound", lambda m: _fmt(m["reachable_frac"])),
        ("reachable at the send instant", lambda m: _fmt(m.get("reachable_instant_frac"))),
        ("PDR / bound", lambda m: _fmt(m["pdr_of_reachable_bound"])),
        (
            "delay mean (ms), excl. discovery",
            lambda m: _fmt(m["delay_ms_mean_excl_discovery"], ".2f"),
        ),
        ("delay mean (ms), from generation", lambda m: _fmt(m["delay_ms_mean"], ".2f")),
        ("hops mean", lambda m: _fmt(m["hops_mean"], ".2f")),
        ("control packets", lambda m: str(m["control_packets"])),
        ("route discoveries", lambda m: str(m["route_discoveries"])),
        ("wall time (s)", lambda m: f"{m['wall_s']:.2f}"),
    ]
    for label, cell in rows:
        table.add_row(label, *(cell(m) for m in runs.values()))
    console.print(table)
