"""`ugvnet node` on a veth pair between two namespaces: routes found and logged, ping over
the data plane, clean stop on SIGTERM (one daemon) and SIGINT (the other): TUN, rules and
routes gone."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.live.conftest import needs_netns
from tests.live.icmp import ping

pytestmark = needs_netns

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _sh(*args: str) -> str:
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def _start(ns: str, iface: str, log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    code = "from ugvnet.cli.app import main; main()"
    cmd = ["ip", "netns", "exec", ns, sys.executable, "-c", code, "node", "--iface", iface]
    return subprocess.Popen(
        cmd + ["--protocol", "aodv"], stdout=log.open("w"), stderr=subprocess.STDOUT, env=env
    )


def _wait_for(log: Path, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in log.read_text():
        assert time.monotonic() < deadline, f"{text!r} not in {log.read_text()}"
        time.sleep(0.05)


def test_node_daemon_on_veth_pair(tmp_path, run_id, clean_host):
    from ugvnet.live.emulate import RUN_DIR

    a, b = f"ugvemu-{run_id}-a", f"ugvemu-{run_id}-b"
    # own the names like an emulator run, so a parallel `--cleanup` leaves them alone
    RUN_DIR.mkdir(parents=True, exist_ok=True)
    (RUN_DIR / f"{run_id}.pid").write_text(f"{os.getpid()}\n")
    _sh("ip", "netns", "add", a)
    _sh("ip", "netns", "add", b)
    procs: list[subprocess.Popen] = []
    try:
        _sh("ip", "-n", a, "link", "add", "radio0", "type", "veth", "peer", "radio0", "netns", b)
        # a real radio's typical setup: a /16 on the interface (connected route in main)
        for ns, addr in ((a, "10.0.0.1/16"), (b, "10.0.0.2/16")):
            _sh("ip", "-n", ns, "addr", "add", addr, "dev", "radio0")
            _sh("ip", "-n", ns, "link", "set", "radio0", "up")
        before_rules = _sh("ip", "-n", a, "rule")
        before_links = _sh("ip", "-n", a, "-o", "link").count("\n")
        logs = [tmp_path / "a.log", tmp_path / "b.log"]
        procs = [_start(a, "radio0", logs[0]), _start(b, "radio0", logs[1])]
        for log in logs:
            _wait_for(log, "listening", 60.0)
        assert "ugv0" in _sh("ip", "-n", a, "link")
        replies = ping(a, "10.0.0.2", 3, 0.3, 10.0)
        assert len(replies) == 3 and all(ttl == 64 for _, ttl, _ in replies)  # one hop
        _wait_for(logs[0], "route 10.0.0.2 via 10.0.0.2 hops 1", 5.0)
        procs[0].send_signal(signal.SIGTERM)
        procs[1].send_signal(signal.SIGINT)
        for p, log in zip(procs, logs, strict=True):
            assert p.wait(timeout=15) == 0, log.read_text()
            assert "stopped" in log.read_text()
        for ns in (a, b):
            assert _sh("ip", "-n", ns, "rule") == before_rules
            assert _sh("ip", "-n", ns, "-o", "link").count("\n") == before_links
            assert _sh("ip", "-n", ns, "route", "show", "table", "655") == ""
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        subprocess.run(["ip", "netns", "del", a], check=False)
        subprocess.run(["ip", "netns", "del", b], check=False)
        (RUN_DIR / f"{run_id}.pid").unlink(missing_ok=True)
