"""Lossy and slow links of the emulated medium (``--link-loss``, ``--link-delay-ms``).

The medium is probed below the routers: node 0 broadcasts numbered UDP datagrams on its
radio interface and node 1 counts what arrives, so the count tests the medium alone (no
route discovery, no Hello-driven breaks). Loss is one independent Bernoulli trial per frame
and link, so the number received out of N is Binomial(N, 1 - P).
"""

from __future__ import annotations

import math
import select
import socket
import struct
import subprocess
import time
import uuid

import pytest
from tests.live.conftest import NETNS_SKIP, needs_netns

pytestmark = needs_netns

PROBE_PORT = 47000
TWO_NODES = {
    "nodes": 2,
    "mobility": {"model": "static", "params": {"positions": [[0.0, 0.0], [100.0, 0.0]]}},
    "traffic": {"flows": [{"src": 0, "dst": 1}]},
}
_STAMP = struct.Struct("!Id")


def _netem_missing() -> str | None:
    """Why tc netem cannot run here (None if it can)."""
    name = f"ugvprobe{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        subprocess.run(
            ["ip", "-n", name, "link", "add", "name", "a", "type", "veth", "peer", "name", "b"],
            check=True,
        )
        done = subprocess.run(
            ["tc", "-n", name, "qdisc", "add", "dev", "a", "root", "netem", "delay", "1ms"],
            capture_output=True,
            text=True,
        )
        return None if done.returncode == 0 else f"tc netem unavailable: {done.stderr.strip()}"
    finally:
        subprocess.run(["ip", "netns", "del", name], check=True)


NETEM_MISSING = _netem_missing() if NETNS_SKIP is None else NETNS_SKIP


def _probe(emu, count: int) -> list[float]:
    """Broadcast ``count`` stamped datagrams from node 0; one-way delays (s) of those node 1
    received. Sent in bursts of 20 that node 1 drains in between (no socket-buffer loss)."""
    from ugvnet.live.dataplane import in_netns

    with in_netns(emu.node_ns(1)):
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with in_netns(emu.node_ns(0)):
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    delays: dict[int, float] = {}
    try:
        rx.bind(("0.0.0.0", PROBE_PORT))
        tx.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        tx.setsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, b"eth0")

        def drain(wait_s: float) -> None:
            end = time.monotonic() + wait_s
            while (left := end - time.monotonic()) > 0 and select.select([rx], [], [], left)[0]:
                data = rx.recv(64)
                seq, sent = _STAMP.unpack(data)
                delays.setdefault(seq, time.monotonic() - sent)

        for seq in range(count):
            tx.sendto(_STAMP.pack(seq, time.monotonic()), ("255.255.255.255", PROBE_PORT))
            if seq % 20 == 19:
                drain(0.002)
        drain(1.0 + 2 * emu.link_delay_ms / 1e3)
    finally:
        rx.close()
        tx.close()
    return list(delays.values())


@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_lossy_link_loses_a_binomial_share_of_frames(run_id, clean_host, loss):
    from ugvnet.live.emulate import Emulation
    from ugvnet.netsim.config import config_from_dict

    n = 2000
    with Emulation(config_from_dict(TWO_NODES), run_id=run_id, link_loss=loss) as emu:
        got = len(_probe(emu, n))
    mean = n * (1 - loss)
    sd = math.sqrt(n * loss * (1 - loss))
    # 4.5 standard deviations: a false failure once in ~150 000 runs; a lossless link
    # (sd 0) must deliver every frame
    assert abs(got - mean) <= 4.5 * sd, (got, mean, sd)


@pytest.mark.skipif(NETEM_MISSING is not None, reason=NETEM_MISSING or "")
def test_slow_link_delays_every_frame(run_id, clean_host):
    from ugvnet.live.emulate import Emulation
    from ugvnet.netsim.config import config_from_dict

    with Emulation(config_from_dict(TWO_NODES), run_id=run_id, link_delay_ms=30.0) as emu:
        delays = sorted(_probe(emu, 200))
    assert len(delays) == 200
    assert delays[0] >= 0.030  # netem never delivers early
    assert delays[len(delays) // 2] < 0.030 + 0.010  # the median: the delay plus the host


@pytest.mark.skipif(NETEM_MISSING is None, reason="tc netem is available here")
def test_delay_without_netem_is_refused_and_leaves_nothing(run_id, clean_host):
    from ugvnet.errors import InputError
    from ugvnet.live.emulate import Emulation
    from ugvnet.netsim.config import config_from_dict

    with (
        pytest.raises(InputError, match="link-delay-ms.*netem"),
        Emulation(config_from_dict(TWO_NODES), run_id=run_id, link_delay_ms=30.0),
    ):
        pass


@pytest.mark.parametrize(
    "option",
    [
        ["--link-loss", "1.0"],
        ["--link-loss", "-0.1"],
        ["--link-loss", "nan"],
        ["--link-delay-ms", "-5"],
        ["--link-delay-ms", "1e9"],
    ],
)
def test_bad_impairment_values_exit_2_with_one_line(option, capsys, clean_host):
    from ugvnet.cli.app import main

    with pytest.raises(SystemExit) as stop:
        main(["emulate", "--nodes", "2", *option])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option[0].lstrip("-") in err
