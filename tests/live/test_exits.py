"""Every way `ugvnet emulate` can end leaves the host as it was: a normal exit (whose PDR
and hop counts also match the simulator on the same static topology), Ctrl-C, SIGTERM, the
failure of one node's router, and kill -9 of the emulator followed by ``--cleanup``."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tests.live.conftest import needs_netns

pytestmark = needs_netns

SRC = str(Path(__file__).resolve().parents[2] / "src")
# a T: 0 - 1 - 2 with 3 hanging off 1 (200 m links, 283 m between 0/2 and 3)
T_TOPOLOGY = """
nodes = 4
[mobility]
model = "static"
[mobility.params]
positions = [[0.0, 0.0], [200.0, 0.0], [400.0, 0.0], [200.0, 200.0]]
[traffic]
flows = [{src = 0, dst = 2}, {src = 3, dst = 0}]
"""


def _cli(*args: str, config: Path | None = None, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    code = "from ugvnet.cli.app import main; main()"
    cmd = [sys.executable, "-c", code, *args]
    if config is not None:
        cmd += ["--config", str(config)]
    return subprocess.Popen(cmd, env=env, text=True, **kw)


def _start(tmp_path: Path, run_id: str, duration: float, *extra: str) -> subprocess.Popen:
    cfg = tmp_path / "t.toml"
    cfg.write_text(T_TOPOLOGY)
    proc = _cli(
        "emulate", "--duration", str(duration), "--prefix", run_id, *extra,
        config=cfg, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    return proc


def _wait_up(proc: subprocess.Popen) -> None:
    assert proc.stderr is not None
    for line in proc.stderr:
        if "routers up" in line:
            return
    raise AssertionError(f"emulator ended before its routers were up: {proc.wait()}")


def test_normal_exit_agrees_with_simulator(tmp_path, run_id, clean_host):
    from tests.live.test_chain import ideal_mac

    from ugvnet.config_io import read_toml
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import simulate

    proc = _start(tmp_path, run_id, 6.0, "--json")
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    m = json.loads(out)
    data = read_toml(tmp_path / "t.toml")
    data.update(duration_s=6.0, link={"mac": ideal_mac()})
    s = simulate(config_from_dict(data)).metrics
    assert m["sent"] == s["sent"] == 40
    assert abs(m["pdr"] - s["pdr"]) <= 0.02
    for fm, fs in zip(m["flows"], s["flows"], strict=True):
        assert abs(fm["pdr"] - fs["pdr"]) <= 0.02
    assert m["hops_histogram"].keys() == s["hops_histogram"].keys() == {"2"}


@pytest.mark.parametrize(
    ("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 1)], ids=["sigint", "sigterm"]
)
def test_interrupted_runs_remove_everything(tmp_path, run_id, clean_host, sig, status):
    proc = _start(tmp_path, run_id, 60.0)
    _wait_up(proc)
    time.sleep(0.5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err


FAULT_AT_S = 1.0
RUN_S = 60.0


def test_router_failure_stops_the_run_and_removes_everything(tmp_path, run_id, clean_host):
    """Node 1's router raises on its first event after FAULT_AT_S (a bug in a user's
    router): the run ends at once with that node and exception named, nothing left."""
    from ugvnet.live.emulate import START_SPREAD_S, Emulation, EmulationError
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.routing import registry

    aodv = registry.get("aodv")

    def faulty(address, params):
        router = aodv(address, params)
        if address == 1:
            handle = router.handle

            def failing_handle(now, event):
                if now > FAULT_AT_S:
                    raise RuntimeError("injected fault")
                return handle(now, event)

            router.handle = failing_handle
        return router

    name = f"faulty-{run_id}"
    registry.register(name, faulty)
    data = {
        "nodes": 3,
        "mobility": {"model": "static", "params": {"positions": [[0, 0], [200, 0], [400, 0]]}},
        "protocol": {"name": name},
        "traffic": {"flows": [{"src": 0, "dst": 2}]},
    }
    try:
        with Emulation(config_from_dict(data), run_id=run_id) as emu:
            t0 = time.monotonic()
            with pytest.raises(EmulationError, match=r"node 1 router failed: .*injected fault"):
                emu.run(RUN_S)
    finally:
        registry.PROTOCOL_REGISTRY.unregister(name)
    # node 1 has an event at least every Hello interval (1 s) and relays CBR from 1 s on,
    # so the run ends START_SPREAD_S + FAULT_AT_S + ~1 s after its start (plus the
    # teardown, slow on a loaded host), far from the RUN_S it would otherwise last
    assert time.monotonic() - t0 < START_SPREAD_S + FAULT_AT_S + RUN_S / 4


def test_kill_9_then_cleanup(tmp_path, run_id, clean_host):
    """After kill -9, ``--cleanup`` (no prefix) removes the dead run and spares a live one."""
    from ugvnet.live.emulate import RUN_DIR, list_run_namespaces

    proc = _start(tmp_path, run_id, 60.0)
    _wait_up(proc)
    proc.kill()
    proc.wait()
    assert len(list_run_namespaces(run_id)) == 5  # medium + 4 nodes left behind
    live = run_id + "l"  # a run whose owner (this process) is alive
    (RUN_DIR / f"{live}.pid").write_text(f"{os.getpid()}\n")
    subprocess.run(["ip", "netns", "add", f"ugvemu-{live}-m"], check=True)
    try:
        done = _cli("emulate", "--cleanup", stdout=subprocess.PIPE)
        out, _ = done.communicate(timeout=60)
        assert done.returncode == 0
        assert list_run_namespaces(run_id) == []
        assert f"ugvemu-{run_id}-m" in out and f"ugvemu-{live}-m" not in out
        assert list_run_namespaces(live) == [f"ugvemu-{live}-m"]
    finally:
        subprocess.run(["ip", "netns", "del", f"ugvemu-{live}-m"], capture_output=True)
        (RUN_DIR / f"{live}.pid").unlink(missing_ok=True)


def test_without_net_admin_one_line_and_status_2(tmp_path):
    cmd = ["setpriv", "--bounding-set=-net_admin", "--inh-caps=-net_admin", "--"]
    env = {**os.environ, "PYTHONPATH": SRC}
    code = "from ugvnet.cli.app import main; main()"
    for sub in (["emulate", "--nodes", "3"], ["node", "--iface", "lo"]):
        done = subprocess.run(
            [*cmd, sys.executable, "-c", code, *sub], capture_output=True, text=True, env=env
        )
        assert done.returncode == 2
        assert done.stderr.count("\n") == 1 and "CAP_NET_ADMIN" in done.stderr
