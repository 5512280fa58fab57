"""The fuzz targets, shared by the CI tests (tests/fuzz/) and the soak script
(benchmarks/fuzz.py). Each target takes one generated case and must either succeed or
raise the documented error (:class:`InputError` for user input, :class:`MessageError` for
AODV bytes); anything else is a bug.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from ugvnet.errors import InputError
from ugvnet.routing.aodv.params import NS3_AODV_SWITCHES

# --------------------------------------------------------------------------- CLI arguments

_NUMBERS = st.one_of(
    st.sampled_from(["0", "-1", "1", "2", "1e300", "-1e300", "nan", "inf", "-inf", "1e-300",
                     "3.5", "true", "", "0x10", "1e9", "100000000", "fast", "\x1b[31m"]),
    st.integers(-(10**12), 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)  # fmt: skip
_OPTIONS = {
    "simulate": ["--nodes", "--duration", "--seed", "--speed", "--pause", "--range",
                 "--k-factor", "--pairs", "--rate", "--size", "--protocol", "--mobility",
                 "--channel", "--mac", "--flow", "--pcap", "--trace-out", "--config"],
    "track": ["--runs", "--seed", "--duration", "--command", "--particles", "--estimators",
              "--out", "--save-data", "--config"],
    "campaign run": ["--jobs", "--out", "--dask"],
    "reproduce": ["--jobs", "--tracking-runs", "--out", "--campaign"],
    "view": ["--html", "--snapshot", "--out"],
}  # fmt: skip
_TEXT = st.one_of(
    st.sampled_from(["aodv", "rwp", "pf", "ekf,nope", "/proc/x", "/nonexistent/dir/f",
                     "/etc/passwd", "..", "local:0", "tcp://", "0:0", "0:999", "unit-disk"]),
    st.text(max_size=12),
)  # fmt: skip


#: Options naming a file or folder that the command writes.
OUTPUT_OPTIONS = frozenset({"--pcap", "--trace-out", "--out", "--save-data", "--html"})
#: How deep under its temporary folder a case runs (:func:`case_folder`): deeper than the
#: ``..`` steps a generated value can hold (12 characters), so no relative path leaves it.
CASE_DEPTH = 6


def contained_output(value: str) -> str:
    """An output path of a generated case, kept inside the case's folder.

    The fuzz runs as root in CI and in the soak: an output option given ``/etc/passwd``
    or a generated ``/q`` overwrote those files. An absolute path becomes the same path
    relative to the case's folder (``etc/passwd``), so the case still names a file in
    folders that do not exist yet, or an existing folder; only ``/dev/null`` and paths
    under ``/proc/`` (writing there fails or changes nothing) stay absolute."""
    if value == "/dev/null" or value.startswith("/proc/") or not value.startswith("/"):
        return value
    return value.lstrip("/") or "."


def case_folder(base: Path) -> Path:
    """A new working folder :data:`CASE_DEPTH` levels under ``base`` (created)."""
    folder = base.joinpath(*["case"] * CASE_DEPTH)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@st.composite
def cli_args(draw) -> list[str]:
    """A command line; its output paths are relative or harmless (:func:`contained_output`),
    to be run in a :func:`case_folder`."""
    command = draw(st.sampled_from(sorted(_OPTIONS)))
    argv = command.split()
    if command == "campaign run":
        argv.append(draw(st.sampled_from(["quick", "/nonexistent.toml", "/dev/null", ""])))
    if command == "view":
        argv.append(draw(st.sampled_from(["run.json.gz", "/dev/null", "/etc/passwd", ".", ""])))
    for _ in range(draw(st.integers(1, 3))):
        option = draw(st.sampled_from(_OPTIONS[command]))
        value = draw(st.one_of(_NUMBERS, _TEXT))
        argv += [option, contained_output(value) if option in OUTPUT_OPTIONS else value]
    return argv


class _WouldRun(Exception):
    """Raised in place of a campaign or tracking study that a fuzzed command line would
    start: the fuzz tests the edge, not hours of simulation."""


#: Small settings put before the fuzzed options (a later option wins), so an accepted
#: ``simulate`` or ``track`` finishes in about a second.
_SMALL = {
    "simulate": ["--duration", "2", "--nodes", "5"],
    "track": ["--runs", "2", "--duration", "60", "--particles", "50"],
}

#: The work budget while fuzzing (docs/budget.md has the real one): an accepted case must
#: finish in well under the soak script's 10 s per case on a loaded machine, so runs
#: beyond these limits are refused by the same :func:`ugvnet.budget.check` that refuses
#: absurd runs for a user. 2e5 estimated events is about 1.5 s of ``simulate``.
FUZZ_MAX_EVENTS = 2e5
FUZZ_MAX_OUTPUT_BYTES = 20e6
FUZZ_MAX_MEMORY_BYTES = 1e9


def _no_render(figure: Any, fname: Any, *args: Any, **kwargs: Any) -> None:
    """Stands in for matplotlib's ``savefig``: the figures are still built from the
    study, but not rasterised (0.3-0.8 s each, matplotlib's own work, not ours)."""
    with open(fname, "wb"):
        pass


#: Commands whose accepted cases run here; campaigns are replaced by :class:`_WouldRun`.
_RUN_HERE = ("simulate", "track")


@contextlib.contextmanager
def small_work() -> Any:
    """The fuzzing work budget (see :data:`FUZZ_MAX_EVENTS`) for the commands that run,
    and no figure rendering."""
    from unittest import mock

    from ugvnet import budget

    real_check = budget.check
    memory = min(budget.available_memory_bytes(), FUZZ_MAX_MEMORY_BYTES)

    def check(estimate: Any, what: str, force: bool = False) -> Any:
        if what not in _RUN_HERE:
            return real_check(estimate, what, force)
        with (
            mock.patch.object(budget, "MAX_EVENTS", FUZZ_MAX_EVENTS),
            mock.patch.object(budget, "MAX_OUTPUT_BYTES", FUZZ_MAX_OUTPUT_BYTES),
            mock.patch.object(budget, "available_memory_bytes", lambda: memory),
        ):
            return real_check(estimate, what, force)

    with (
        mock.patch.object(budget, "check", check),
        mock.patch("matplotlib.figure.Figure.savefig", _no_render),
    ):
        yield


def run_cli(argv: list[str], small: bool = True) -> int:
    """Run the CLI in-process on ``argv``; return the exit status. Status 2 must come with
    exactly one ``ugvnet: error:`` line and no traceback. ``small`` puts :data:`_SMALL`
    before the options (a configuration file's own sizes are kept with ``small=False``)."""
    from unittest import mock

    from ugvnet.cli.app import main

    command = argv[0]
    if small and command in _SMALL:
        argv = [command, *_SMALL[command], *argv[1:]]

    def would_run(*args: Any, **kwargs: Any) -> Any:
        raise _WouldRun

    err = io.StringIO()
    with (
        small_work(),
        mock.patch("ugvnet.cli.campaign.run_with_progress", would_run),
        mock.patch("ugvnet.experiments.tracking_run.run_stored_tracking", would_run),
        contextlib.redirect_stderr(err),
        contextlib.redirect_stdout(io.StringIO()),
    ):
        try:
            main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except _WouldRun:
            code = 0
        else:
            code = 0
    lines = err.getvalue().strip().splitlines()
    if code == 2:
        assert len([ln for ln in lines if ln.startswith("ugvnet: error:")]) == 1, lines
        assert "Traceback" not in err.getvalue()
    assert code in (0, 2), (argv, code, lines[-3:])
    return code


# --------------------------------------------------------------------------- TOML configs

#: The characters of generated TOML text: TOML's structure and a few of its values.
TOML_CHARS = "[]{}=.\"'ab1 \n#"

_LEAF = st.one_of(
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)


def _values(depth: int = 2) -> st.SearchStrategy[Any]:
    if depth == 0:
        return _LEAF
    return st.one_of(
        _LEAF,
        st.lists(_values(depth - 1), max_size=3),
        st.dictionaries(st.text(max_size=6), _values(depth - 1), max_size=3),
    )


def mutated(valid: dict[str, Any]) -> st.SearchStrategy[dict[str, Any]]:
    """``valid`` with 1-3 keys (at any depth) replaced by arbitrary values or added."""

    @st.composite
    def build(draw) -> dict[str, Any]:
        import copy

        data = copy.deepcopy(valid)
        for _ in range(draw(st.integers(1, 3))):
            table = data
            while True:
                keys = [k for k, v in table.items() if isinstance(v, dict)]
                if not keys or draw(st.booleans()):
                    break
                table = table[draw(st.sampled_from(sorted(keys)))]
            key = draw(st.one_of(st.sampled_from(sorted(table) or ["x"]), st.text(max_size=6)))
            table[key] = draw(_values())
        return data

    return build()


VALID_SIMULATION = {
    "nodes": 6,
    "duration_s": 3.0,
    "seed": 1,
    "mobility": {"model": "rwp", "params": {"speed_mps": 20.0, "pause_s": 0.0}},
    "channel": {"model": "unit-disk", "range_m": 250.0},
    "link": {"mac": "none", "cw_min": 31, "cw_max": 1023},
    "traffic": {"pairs": 1, "rate_pps": 4.0, "start_s": 1.0},
    "protocol": {"name": "aodv", "params": {"hello_interval_s": 1.0}},
    "area": {"width_m": 500.0, "height_m": 500.0},
}
#: The same scenario under ``dcf`` with every ns-3 3.44 AODV switch on (the departures that
#: ``validate_ns3.py --ns3-aodv`` reproduces), so mutations reach those code paths too.
VALID_SIMULATION_NS3 = {
    **VALID_SIMULATION,
    "link": {"mac": "dcf", "jitter_step_s": 0.001},
    "protocol": {
        "name": "aodv",
        "params": {"hello_mode": "all", **NS3_AODV_SWITCHES},
    },
}


def simulation_configs() -> st.SearchStrategy[dict[str, Any]]:
    """Mutations of the RFC scenario and of its ns-3-switches twin."""
    return st.one_of(mutated(VALID_SIMULATION), mutated(VALID_SIMULATION_NS3))


VALID_TRACKING = {"runs": 2, "duration_s": 60.0, "seed": 1, "estimators": ["ekf"], "particles": 50}
VALID_NODE = {
    "protocol": {"name": "aodv", "params": {"hello_interval_s": 1.0}},
    "jitter_max_s": 0.01,
    "seed": 1,
    "cbr_port": 9,
}
VALID_CAMPAIGN = {
    "name": "fuzz",
    "duration_s": 10.0,
    "protocols": ["aodv"],
    "network": {"range_m": 250.0, "area_m": [500.0, 500.0]},
    "mobility": {"model": "rwp", "speed_mps": 10.0},
    "traffic": {"rate_pps": 2.0, "start_s": 1.0},
    "sweep": {"n_nodes": [5], "distributions": 1, "pairs": 1},
}


def check_simulation_config(data: dict[str, Any], run: bool = True) -> None:
    """Validate (and, if valid and small, run) a mutated simulation configuration."""
    from ugvnet import budget
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import simulate

    try:
        cfg = config_from_dict(data)
        estimate = budget.check(budget.simulation_estimate(cfg), "simulate")
    except InputError:
        return
    small = estimate.events < FUZZ_MAX_EVENTS and estimate.memory_bytes < FUZZ_MAX_MEMORY_BYTES
    if run and small and cfg.outputs.pcap is None and cfg.outputs.trace_out is None:
        try:
            simulate(cfg)
        except InputError:
            pass  # e.g. a trace path that does not exist: refused when the run is built


def check_tracking_config(data: dict[str, Any]) -> None:
    from ugvnet.config_io import build_model
    from ugvnet.estimation.config import TrackingConfig

    try:
        build_model(TrackingConfig, data)
    except InputError:
        return


def check_campaign_config(data: dict[str, Any]) -> None:
    from ugvnet import budget
    from ugvnet.experiments.config import build_campaign
    from ugvnet.experiments.expand import expand

    try:
        campaign = build_campaign(data)
        budget.check(budget.campaign_estimate(campaign), "campaign")
    except InputError:
        return
    expand(campaign)


def check_node_config(data: dict[str, Any]) -> None:
    """Validate a mutated ``ugvnet node --config`` (the daemon itself needs an interface)."""
    from ugvnet.config_io import build_model
    from ugvnet.live.daemon import NodeConfig
    from ugvnet.routing import registry

    try:
        cfg = build_model(NodeConfig, data)
        # what run_node does before it opens the interface
        registry.get(cfg.protocol.name)(1, cfg.protocol.params or None)
    except InputError:
        return


def _toml_string(text: str) -> str:
    escaped = []
    for ch in text:
        if ch in '"\\' or ord(ch) < 0x20 or ord(ch) == 0x7F:
            escaped.append(f"\\u{ord(ch):04X}")
        else:
            escaped.append(ch)
    return '"' + "".join(escaped) + '"'


def toml_value(value: Any) -> str:
    """``value`` (bool, int, float, str, list, dict) as a TOML value, tables inline."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)  # nan, inf, -inf, 1e+20 and 1.5 are all TOML
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{_toml_string(k)} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_text(data: dict[str, Any]) -> str:
    """A TOML document whose parse is ``data`` (one quoted key per top-level line)."""
    return "".join(f"{_toml_string(k)} = {toml_value(v)}\n" for k, v in data.items())


#: Command line of each command that reads a TOML file, ``{config}`` standing for it.
_CONFIG_COMMANDS = {
    "simulate": ["simulate", "--config", "{config}"],
    "track": ["track", "--config", "{config}", "--out", "track-out"],
    "campaign": ["campaign", "run", "{config}", "--out", "campaign-out"],
    "reproduce": ["reproduce", "--campaign", "{config}", "--out", "reproduce-out"],
}
VALID_FILES = {
    "simulate": lambda: VALID_SIMULATION,
    "track": lambda: VALID_TRACKING,
    "campaign": lambda: VALID_CAMPAIGN,
    "reproduce": lambda: VALID_CAMPAIGN,
}


def config_files() -> st.SearchStrategy[tuple[str, dict[str, Any]]]:
    """(command, mutated configuration) for every command with a TOML file."""
    return st.one_of(
        [st.tuples(st.just(name), mutated(make())) for name, make in VALID_FILES.items()]
    )


def check_config_file(case: tuple[str, dict[str, Any]]) -> int:
    """Write the case's configuration as ``fuzz-config.toml`` in the current directory
    and run its command on it (:func:`run_cli`, the file's own sizes kept)."""
    command, data = case
    path = Path("fuzz-config.toml").resolve()
    path.write_text(toml_text(data), encoding="utf-8")
    return run_cli([a.replace("{config}", str(path)) for a in _CONFIG_COMMANDS[command]], False)


def check_toml_text(text: str) -> None:
    from ugvnet.config_io import parse_toml

    try:
        parse_toml(text)
    except InputError:
        return


# --------------------------------------------------------------------------- AODV codec


def check_aodv_bytes(payload: bytes) -> None:
    from ugvnet.routing.aodv.messages import MessageError, decode, encode

    try:
        msg = decode(payload)
    except MessageError:
        return
    assert decode(encode(msg)) == msg
