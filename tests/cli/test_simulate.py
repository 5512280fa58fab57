"""`ugvnet simulate`: JSON output, summary, config files, and one-line errors for bad input."""

import json

import pytest

from ugvnet.cli.app import main

REQUIRED = (
    "pdr",
    "delay_ms_mean",
    "delay_ms_mean_excl_discovery",
    "sent",
    "received",
    "control_packets",
    "route_discoveries",
    "drops",
    "reachable_frac",
    "events",
    "wall_s",
)


def run(capsys, *args: str) -> tuple[int, str, str]:
    try:
        main(["simulate", *args])
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out, err = capsys.readouterr()
    return code, out, err


def test_json_has_the_documented_metrics(capsys) -> None:
    code, out, _ = run(capsys, "--nodes", "12", "--duration", "6", "--seed", "2", "--json")
    assert code == 0
    metrics = json.loads(out)
    assert set(REQUIRED) <= set(metrics)
    assert metrics["nodes"] == 12 and metrics["duration_s"] == 6.0
    assert 0.0 <= metrics["pdr"] <= 1.0
    assert metrics["received"] <= metrics["sent"]
    assert set(metrics["drops"]) >= {"no_route", "queue_overflow", "ttl", "link_break"}


def test_options_override_the_config_file(capsys, tmp_path) -> None:
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        'nodes = 5\nduration_s = 4.0\n[mobility]\nmodel = "static"\n'
        "[mobility.params]\npositions = [[0, 0], [200, 0], [400, 0], [600, 0], [800, 0]]\n"
        "[traffic]\nflows = [{src = 0, dst = 4}]\n"
    )
    code, out, _ = run(capsys, "--config", str(cfg), "--duration", "6", "--json")
    assert code == 0
    m = json.loads(out)
    assert m["duration_s"] == 6.0 and m["nodes"] == 5
    assert m["pdr"] == 1.0 and m["hops_max"] == 4 and m["sent"] == 20


def test_summary_is_readable(capsys, tmp_path) -> None:
    pcap, trace = tmp_path / "run.pcap", tmp_path / "run.ns2"
    code, out, _ = run(
        capsys, "-n", "10", "-d", "5", "--pcap", str(pcap), "--trace-out", str(trace)
    )
    assert code == 0
    assert "PDR" in out and "reachability bound" in out and "route discoveries" in out
    assert pcap.stat().st_size > 24 and "setdest" in trace.read_text()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--range", "0"], "--range"),
        (["--range", "-5"], "--range"),
        (["--nodes", "1"], "--nodes"),
        (["--nodes", "4", "--flow", "2:2"], "--flow"),
        (["--nodes", "4", "--flow", "0:9"], "--flow"),
        (["--protocol", "no-such-protocol"], "--protocol"),
        (["--mobility", "no-such-model"], "--mobility"),
        (["--mobility", "trace", "--trace", "/no/such/trace.ns2"], "--trace"),
        (["--speed", "10", "--mobility", "static"], "speed"),
    ],
)
def test_bad_input_is_one_line_and_status_2(capsys, args, field) -> None:
    code, out, err = run(capsys, "--duration", "2", *args)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith(f"ugvnet: error: {field}")


def test_unreadable_trace_file_is_one_line(capsys, tmp_path) -> None:
    bad = tmp_path / "bad.ns2"
    bad.write_text("$node_(0) set X_ 1.0\nthis is not ns-2\n")
    code, _, err = run(capsys, "--nodes", "1", "--mobility", "trace", "--trace", str(bad))
    assert code == 2 and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "--nodes", "2", "--mobility", "trace", "--trace", str(bad))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "bad.ns2" in err
