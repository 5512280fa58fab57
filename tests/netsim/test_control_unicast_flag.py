"""``ControlReceived.unicast``: every link layer says whether a control frame was addressed
to the receiving node or broadcast (ns-3's ``RouteInput`` treats the two differently;
docs/ns3-validation.md item 16)."""

import numpy as np
import pytest

from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.base import BROADCAST, ControlReceived, Router, SendControl

UNICAST_TO_0 = b"u" * 8
BROADCAST_MSG = b"b" * 8


class Talker(Router):
    """Node 1 sends one control message to node 0 and one broadcast at start; every node
    records (payload, sender, unicast) of what it hears."""

    def __init__(self, address: int, params) -> None:
        self.address = address
        self.stats = {}
        self.heard: list[tuple[bytes, int, bool]] = []

    def start(self, now):
        if self.address == 1:
            return [
                SendControl(UNICAST_TO_0, 0, 1, jitter=False),
                SendControl(BROADCAST_MSG, BROADCAST, 1, jitter=False),
            ]
        return []

    def handle(self, now, event):
        if isinstance(event, ControlReceived):
            self.heard.append((event.payload, event.sender, event.unicast))
        return []


@pytest.mark.parametrize("mac", ["ideal", "csma", "dcf"])
def test_unicast_flag_tells_an_addressed_frame_from_a_broadcast(mac) -> None:
    cfg = config_from_dict(
        {"nodes": 3, "duration_s": 1.0, "traffic": {"pairs": 0}, "link": {"mac": mac}}
    )
    mobility = StaticMobility(np.array([[0.0, 0.0], [200.0, 0.0], [400.0, 0.0]]), 1.0)
    res = simulate(cfg, mobility=mobility, router_factory=Talker)
    assert sorted(res.routers[0].heard) == [(BROADCAST_MSG, 1, False), (UNICAST_TO_0, 1, True)]
    assert res.routers[2].heard == [(BROADCAST_MSG, 1, False)]  # not the addressee


def test_a_driver_that_cannot_tell_reports_a_broadcast() -> None:
    assert ControlReceived(b"x", 3, 1).unicast is False
