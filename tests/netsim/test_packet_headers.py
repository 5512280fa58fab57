"""Data-packet headers in the simulator: immutable, and consistent in every frame on the air.

Under the ``dcf`` MAC a data frame can reach its next hop while every ACK is lost: the
receiver routes the packet on, and the sender is told that the link failed and routes it
again. Each of them holds its own header (headers are immutable), so neither sees the
other's changes. Before headers were immutable both edited one shared object, and the
sender re-sent a header carrying the receiver's visit and TTL decrement.
"""

from __future__ import annotations

import dataclasses

import pytest

from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.frame import DATA, Frame
from ugvnet.netsim.node import NodeDriver
from ugvnet.netsim.runlog import RunRecorder
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.base import DataPacket

TTL = 64


class DataFrameLog(RunRecorder):
    """Keeps ``(sender, ip ttl, header)`` of every data frame put on the air."""

    def __init__(self) -> None:
        super().__init__()
        self.frames: list[tuple[int, int, DataPacket]] = []

    def record(self, t_s: float, frame: Frame) -> None:
        super().record(t_s, frame)
        if frame.kind == DATA:
            assert frame.packet is not None
            self.frames.append((frame.sender, frame.ttl, frame.packet))


def test_headers_cannot_be_edited_and_with_routing_copies_every_other_field() -> None:
    p = DataPacket(7, 0, 2, 10, 0.5, flow=3, seq=4, ttl=9, hops=1, visited=(0, 1), datagram=b"x")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.ttl = 3  # type: ignore[misc]
    q = p.with_routing(8, 2, (0, 1, 5), 1)
    assert q == dataclasses.replace(p, ttl=8, hops=2, visited=(0, 1, 5), local_hops=1)
    assert (p.ttl, p.hops, p.visited, p.local_hops) == (9, 1, (0, 1), 0)


def test_dcf_ack_losses_leave_every_header_on_the_air_consistent(monkeypatch) -> None:
    failures: list[tuple[int, int, int]] = []
    link_failed = NodeDriver.link_failed

    def spy(self: NodeDriver, frame: Frame, now: float) -> None:
        if frame.kind == DATA:
            assert frame.packet is not None
            failures.append((frame.packet.uid, frame.sender, frame.next_hop))
        link_failed(self, frame, now)

    monkeypatch.setattr(NodeDriver, "link_failed", spy)
    cfg = config_from_dict(
        {
            "nodes": 35,
            "duration_s": 12.0,
            "seed": 2,
            "area": {"width_m": 1000.0, "height_m": 800.0},
            "protocol": {"name": "locpred"},
            "mobility": {"model": "rwp", "params": {"speed_mps": 20.0}},
            "channel": {"model": "rician"},
            "link": {"mac": "dcf"},
            "traffic": {"pairs": 5, "rate_pps": 8.0, "ttl": TTL},
        }
    )
    log = DataFrameLog()
    res = simulate(cfg, recorder=log)
    # the case under test happened: failures reported for frames the next hop received
    received = {(uid, a, b) for uid, hops in res.paths.items() for _, a, b in hops}
    assert sum(f in received for f in failures) >= 10
    assert len(log.frames) == res.metrics["data_transmissions"]
    for sender, ip_ttl, p in log.frames:
        assert p.visited[-1] == sender  # the header a node sends records its own visit
        assert p.hops == len(p.visited) - 1
        assert ip_ttl == p.ttl == TTL - p.hops  # one decrement per forwarding node
        assert len(set(p.visited)) == len(p.visited)  # LocPred's loop guard held
