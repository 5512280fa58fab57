"""The fuzz targets, shared by the CI tests (tests/fuzz/) and the soak script
(benchmarks/fuzz.py). Each target takes one generated case and must either succeed or
raise the documented error (:class:`InputError` for user input, :class:`MessageError` for
AODV bytes); anything else is a bug.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

from hypothesis import strategies as st

from ugvnet.errors import InputError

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
}  # fmt: skip
_TEXT = st.one_of(
    st.sampled_from(["aodv", "rwp", "pf", "ekf,nope", "/proc/x", "/nonexistent/dir/f",
                     "/etc/passwd", "..", "local:0", "tcp://", "0:0", "0:999", "unit-disk"]),
    st.text(max_size=12),
)  # fmt: skip


@st.composite
def cli_args(draw) -> list[str]:
    command = draw(st.sampled_from(sorted(_OPTIONS)))
    argv = command.split()
    if command == "campaign run":
        argv.append(draw(st.sampled_from(["quick", "/nonexistent.toml", "/dev/null", ""])))
    for _ in range(draw(st.integers(1, 3))):
        argv += [draw(st.sampled_from(_OPTIONS[command])), draw(st.one_of(_NUMBERS, _TEXT))]
    return argv


class _WouldRun(Exception):
    """Raised in place of a campaign or tracking study that a fuzzed command line would
    start: the fuzz tests the edge, not hours of simulation."""


#: Small settings put before the fuzzed options (a later option wins), so an accepted
#: ``simulate`` or ``track`` finishes in about a second.
_SMALL = {
    "simulate": ["--duration", "2", "--nodes", "5"],
    "track": ["--runs", "2", "--duration", "60"],
}


def run_cli(argv: list[str]) -> int:
    """Run the CLI in-process on ``argv``; return the exit status. Status 2 must come with
    exactly one ``ugvnet: error:`` line and no traceback."""
    from unittest import mock

    from ugvnet.cli.app import main

    command = argv[0]
    if command in _SMALL:
        argv = [command, *_SMALL[command], *argv[1:]]

    def would_run(*args: Any, **kwargs: Any) -> Any:
        raise _WouldRun

    err = io.StringIO()
    with (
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
VALID_TRACKING = {"runs": 2, "duration_s": 60.0, "seed": 1, "estimators": ["ekf"]}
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
    if run and estimate.events < 2e5 and cfg.outputs.pcap is None and cfg.outputs.trace_out is None:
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
