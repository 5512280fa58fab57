"""Every malformed input of issue 16 gives exit status 2 and one line naming what was wrong.

Each row is argv (``{tmp}`` is replaced by a temporary folder holding the files below) and a
text the one error line must contain (usually the option or key the user typed). All run
in-process through :func:`ugvnet.cli.app.main` and must fail before any real work starts,
so the whole table takes a few seconds.
"""

from __future__ import annotations

import os
import time

import pytest

from ugvnet.cli.app import main

FILES = {
    "binary.toml": b"\x7fELF\x02\x01\x01\x00\x00\x00\xff\xfe\x00",
    "deep_arrays.toml": b"a = " + b"[" * 4000 + b"]" * 4000 + b"\n",
    "deep_tables.toml": ("[" + ".".join(["a"] * 3000) + "]\n").encode(),
    "deep_dotted.toml": (".".join(["a"] * 3000) + " = 1\n").encode(),
    "deep_inline.toml": b"a = " + b"{b = " * 3000 + b"1" + b"}" * 3000 + b"\n",
    "syntax.toml": b"nodes = = 3\n",
    "empty.toml": b"",
    "dots.toml": b'name = ".."\n',
    "inf_duration.toml": b"duration_s = inf\n",
    "pairs.toml": b"[sweep]\npairs = 1e9\n",
    "tiny_area.toml": b"[network]\narea_m = [1e-300, 1e-300]\n",
    "seed_bool.toml": b"seed = true\n",
    "duration_bool.toml": b"duration_s = true\n",
    "fast.toml": b'[mobility]\nmodel = "rwp"\n[mobility.params]\nspeed_mps = "fast"\n',
    "exponent.toml": b"[channel]\npath_loss_exponent = 1e-300\n",
    "hello.toml": b"[protocol.params]\nhello_interval_s = 1e-9\n",
    "lifetime.toml": b"[protocol.params]\nactive_route_timeout_s = 1e12\n",
    "cw.toml": b"[link]\ncw_min = 100\ncw_max = 10\n",
    "rate_inf.toml": b"[link]\ndata_rate_bps = inf\n",
    "start_late.toml": b"duration_s = 10.0\n[traffic]\nstart_s = 50.0\n",
    "stop_late.toml": b"duration_s = 10.0\n[traffic]\nstop_s = 50.0\n",
    "service_param.toml": b'[[services]]\nname = "localization"\n[services.params]\neta = "x"\n',
    "bad_key\x1b.toml": b'"key\\u001b[31m" = 1\n',
    "x0_nan.toml": b"x0_hat = [nan, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
    "p_miss.toml": b"p_miss = 0.999\n",
    "eta.toml": b"eta = 1e300\n",
    "z0.toml": b"z0_db = [90.0, 91.0]\n",
    "campaign_stop.toml": b"duration_s = 50.0\n[traffic]\nstop_s = 80.0\n",
    "trace_far.ns2": b"$node_(0) set X_ 1e300\n$node_(1) set X_ 0\n",
    "trace_late.ns2": b'$node_(1) set X_ 0\n$ns_ at 1e300 "$node_(0) setdest 1 1 1"\n',
    "trace_slow.ns2": b'$node_(1) set X_ 0\n$ns_ at 0 "$node_(0) setdest 100 0 1e-300"\n',
    "unknown_key.toml": b"nodes = 5\nbogus_key = 3\n",
    "negative_duration.toml": b"duration_s = -5.0\n",
    "nan_duration.toml": b"duration_s = nan\n",
    "nodes_text.toml": b'nodes = "many"\n',
    "sweep_text.toml": b'[sweep]\nnodes = ["a"]\n',
    "sweep_huge.toml": b"[sweep]\nnodes = [1000000000]\n",
    "track_unknown.toml": b"runs = 5\nbogus = 1\n",
    "track_runs.toml": b"runs = -3\n",
}

CASES = [
    # --- simulate: numbers out of range, non-finite, huge work
    (["simulate", "-n", "5", "-d", "1e15"], "--duration"),
    (["simulate", "-n", "5", "-d", "1e8"], "--force"),
    (["simulate", "--rate", "inf"], "--rate"),
    (["simulate", "--rate", "1e12"], "--rate"),
    (["simulate", "--rate", "1e6"], "--force"),
    (["simulate", "-n", "100000000"], "--nodes"),
    (["simulate", "-n", "100000"], "--force"),
    (["simulate", "--duration", "1e12"], "--duration"),
    (["simulate", "--speed", "1e300", "-d", "5"], "--speed"),
    (["simulate", "--speed", "fast"], "--speed"),
    (["simulate", "-m", "gauss-markov", "--speed", "-3"], "--speed"),
    (["simulate", "--range", "inf"], "--range"),
    (["simulate", "--k-factor", "inf"], "--k-factor"),
    (["simulate", "--seed", "-1"], "--seed"),
    (["simulate", "-n", "3.5"], "--nodes"),
    (["simulate", "--flow", "0:0"], "--flow"),
    (["simulate", "-n", "4", "--pairs", "13"], "--pairs"),
    (["simulate", "--pcap", "/proc/x.pcap", "-d", "2"], "--pcap"),
    (["simulate", "--pcap", "{tmp}", "-d", "2"], "--pcap"),
    (["simulate", "--trace-out", "{tmp}/empty.toml/x", "-d", "2"], "--trace-out"),
    (["simulate", "-p", "aodv,bogus", "-d", "2"], "--protocol"),
    (["simulate", "-m", "trace", "--trace", "{tmp}/trace_far.ns2", "-n", "2"], ".ns2:1"),
    (["simulate", "-m", "trace", "--trace", "{tmp}/trace_late.ns2", "-n", "2"], "event times"),
    (["simulate", "-m", "trace", "--trace", "{tmp}/trace_slow.ns2", "-n", "2"], "a speed of"),
    # --- simulate: configuration files
    (["simulate", "--config", "{tmp}/binary.toml"], "--config"),
    (["simulate", "--config", "{tmp}/deep_arrays.toml"], "nested"),
    (["simulate", "--config", "{tmp}/deep_tables.toml"], "nested"),
    (["simulate", "--config", "{tmp}/deep_dotted.toml"], "nested"),
    (["simulate", "--config", "{tmp}/deep_inline.toml"], "nested"),
    (["simulate", "--config", "{tmp}/syntax.toml"], "valid TOML"),
    (["simulate", "--config", "{tmp}/seed_bool.toml"], "seed"),
    (["simulate", "--config", "{tmp}/duration_bool.toml"], "duration_s"),
    (["simulate", "--config", "{tmp}/fast.toml"], "mobility.params.speed_mps"),
    (["simulate", "--config", "{tmp}/exponent.toml"], "channel.path_loss_exponent"),
    (["simulate", "--config", "{tmp}/hello.toml"], "protocol.params.hello_interval_s"),
    (["simulate", "--config", "{tmp}/lifetime.toml"], "protocol.params.active_route_timeout_s"),
    (["simulate", "--config", "{tmp}/cw.toml"], "link.cw_min"),
    (["simulate", "--config", "{tmp}/rate_inf.toml"], "link.data_rate_bps"),
    (["simulate", "--config", "{tmp}/start_late.toml"], "traffic.start_s"),
    (["simulate", "--config", "{tmp}/stop_late.toml"], "traffic.stop_s"),
    (["simulate", "--config", "{tmp}/service_param.toml"], "services.0.params.eta"),
    (["simulate", "--config", "{tmp}/bad_key\x1b.toml"], "\\x1b"),
    # --- track
    (["track", "--runs", "1000000000"], "--runs"),
    (["track", "--runs", "1000000"], "--force"),
    (["track", "--particles", "1000000000", "--estimators", "pf"], "--particles"),
    (["track", "--particles", "1", "--estimators", "pf"], "--particles"),
    (["track", "--estimators", "ekf,nope"], "--estimators"),
    (["track", "--duration", "nan"], "--duration"),
    (["track", "--out", "/proc/x"], "--out"),
    (["track", "--out", "{tmp}/empty.toml"], "--out"),
    (["track", "--save-data", "{tmp}/empty.toml/a.npz"], "--save-data"),
    (["track", "--save-data", "{tmp}"], "--save-data"),
    (["track", "--store", "everything"], "--store"),
    (["track", "--chunk", "5"], "--chunk"),
    (["track", "--store", "summary", "--chunk", "0"], "--chunk"),
    (["track", "--store", "summary", "--save-data", "{tmp}/a.npz"], "--save-data"),
    (["track", "--store", "summary", "--estimators", "ekf,pf"], "pf"),
    # two outputs that each pass alone: the folder --out creates, or one path written twice
    (["track", "--save-data", "{tmp}/new", "--out", "{tmp}/new"], "--save-data"),
    (["track", "--save-data", "{tmp}/new", "--out", "{tmp}/new/sub"], "--save-data"),
    (["simulate", "--pcap", "{tmp}/same", "--html", "{tmp}/same"], "--html"),
    (["simulate", "--pcap", "{tmp}/same", "--trace-out", "{tmp}/same"], "--trace-out"),
    (["simulate", "--save-run", "{tmp}/s", "--snapshot", "1", "--out", "{tmp}/s"], "--save-run"),
    (
        ["simulate", "-p", "aodv,locpred", "--html", "{tmp}/r", "--save-run", "{tmp}/r"],
        "--save-run",
    ),
    (["track", "--config", "{tmp}/x0_nan.toml"], "x0_hat"),
    (["track", "--config", "{tmp}/p_miss.toml"], "p_miss"),
    (["track", "--config", "{tmp}/eta.toml"], "eta"),
    (["track", "--config", "{tmp}/z0.toml"], "z0_db"),
    (["track", "--config", "{tmp}/binary.toml"], "--config"),
    # --- campaign, results, reproduce
    (["campaign", "run", "{tmp}/empty.toml"], "empty"),
    (["campaign", "run", "{tmp}/dots.toml"], "name"),
    (["campaign", "run", "{tmp}/inf_duration.toml"], "duration_s"),
    (["campaign", "run", "{tmp}/pairs.toml"], "sweep.pairs"),
    (["campaign", "run", "{tmp}/tiny_area.toml"], "network.area_m"),
    (["campaign", "run", "{tmp}/seed_bool.toml"], "seed"),
    (["campaign", "run", "{tmp}/campaign_stop.toml"], "stop_s"),
    (["campaign", "run", "{tmp}/deep_arrays.toml"], "nested"),
    (["campaign", "run", "{tmp}/binary.toml"], "binary"),
    (["campaign", "run", "quick", "--jobs", "100000"], "--jobs"),
    (["campaign", "run", "quick", "--jobs", "0"], "--jobs"),
    (["campaign", "run", "quick", "--out", "{tmp}/empty.toml"], "--out"),
    (["campaign", "run", "quick", "--dask", "nonsense"], "dask"),
    (["results", "export", "{tmp}/absent"], "FOLDER"),
    (["results", "export", "{tmp}", "--format", "xml"], "--format"),
    (["reproduce", "--out", "{tmp}/empty.toml"], "--out"),
    (["reproduce", "--out", "/proc/x"], "--out"),
    (["reproduce", "--jobs", "0"], "--jobs"),
    (["reproduce", "--tracking-runs", "0"], "--tracking-runs"),
    # --- the hardening pass: unknown keys, wrong types, special files, outputs checked
    # before the run, worker counts that would start thousands of processes
    (["simulate", "--config", "{tmp}/unknown_key.toml"], "bogus_key"),
    (["simulate", "--config", "{tmp}/negative_duration.toml"], "duration_s"),
    (["simulate", "--config", "{tmp}/nan_duration.toml"], "duration_s"),
    (["simulate", "--config", "{tmp}/nodes_text.toml"], "nodes"),
    (["simulate", "--config", "{tmp}/fifo"], "--config"),
    (["simulate", "--config", "/dev/zero"], "--config"),
    (["simulate", "--config", "{tmp}/absent.toml"], "--config"),
    (["simulate", "--html", "{tmp}/empty.toml/x.html"], "--html"),
    (["simulate", "--save-run", "{tmp}"], "--save-run"),
    (["simulate", "--snapshot", "1", "--out", "{tmp}/empty.toml/snap"], "--out"),
    (["simulate", "-p", "aodv,locpred", "--html", "{tmp}/empty.toml/x.html"], "--html"),
    (["track", "--config", "{tmp}/track_unknown.toml"], "bogus"),
    (["track", "--config", "{tmp}/track_runs.toml"], "runs"),
    (["track", "--config", "{tmp}/fifo"], "--config"),
    (["track", "--preset", "nope"], "preset"),
    (["campaign", "run", "{tmp}/unknown_key.toml"], "bogus_key"),
    (["campaign", "run", "{tmp}/negative_duration.toml"], "duration_s"),
    (["campaign", "run", "{tmp}/sweep_text.toml"], "sweep.nodes"),
    (["campaign", "run", "{tmp}/sweep_huge.toml"], "sweep.nodes"),
    (["campaign", "run", "{tmp}/fifo"], "campaign"),
    (["campaign", "run", "/dev/zero"], "campaign"),
    (["campaign", "run", "{tmp}/absent.toml"], "campaign"),
    (["campaign", "run", "quick", "--dask", "local:100000"], "local:100000"),
    (["config", "show", "bogus"], "preset"),
    (["reproduce", "--dask", "nonsense", "--out", "{tmp}/rep"], "dask"),
    (["reproduce", "--dask", "local:100000", "--out", "{tmp}/rep"], "local:100000"),
    (["reproduce", "--tracking-preset", "nope", "--out", "{tmp}/rep"], "preset"),
    (["reproduce", "--campaign", "{tmp}/unknown_key.toml", "--out", "{tmp}/rep"], "bogus_key"),
    (["reproduce", "--campaign", "/dev/zero", "--out", "{tmp}/rep"], "campaign"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("bad-input")
    for name, data in FILES.items():
        (folder / name).write_bytes(data)
    os.mkfifo(folder / "fifo")  # reading it would wait for a writer for ever
    # Import the commands' modules once, so the time limit below measures the check alone.
    import ugvnet.estimation.study  # noqa: F401
    import ugvnet.experiments.runner  # noqa: F401
    import ugvnet.netsim.simulation  # noqa: F401
    import ugvnet.report.tracking_figures  # noqa: F401

    return folder


@pytest.mark.parametrize(("argv", "expected"), CASES, ids=[" ".join(c[0]) for c in CASES])
def test_malformed_input_is_one_line_and_status_2(files, capsys, argv, expected) -> None:
    args = [a.replace("{tmp}", str(files)) for a in argv]
    started = time.perf_counter()
    with pytest.raises(SystemExit) as info:
        main(args)
    elapsed = time.perf_counter() - started
    out, err = capsys.readouterr()
    assert info.value.code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ugvnet: error: ")
    assert expected in lines[0]
    assert "Traceback" not in err and "\x1b" not in err
    assert "Input should" not in err  # plain words, not pydantic's phrasing
    assert elapsed < 10.0
    assert not (files / "rep").exists()  # refused before reproduce created its folder
