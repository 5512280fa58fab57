"""Stepped broadcast jitter (``link.jitter_step_s``), as ns-3 3.44's AODV draws it.

ns-3's ``aodv::RoutingProtocol`` schedules every RREQ it sends or forwards, every Hello and
every broadcast RERR ``MilliSeconds(m_uniformRandomVariable->GetInteger(0, 10))`` later:
a whole number of milliseconds from 0 to 10, both ends included. The default stays the
continuous ``U(0, jitter_max_s)`` of RFC 5148.
"""

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.jitter import SteppedJitterSource
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.base import BROADCAST, ControlReceived, Router, SendControl


def test_draws_are_whole_milliseconds_0_to_10_each_equally_likely() -> None:
    src = SteppedJitterSource(np.random.default_rng(7), 0.010, 0.001, block=1000)
    draws = np.array([src.draw() for _ in range(22_000)])  # several blocks
    k = draws / 0.001
    assert np.allclose(k, np.round(k), atol=1e-9)  # whole milliseconds
    counts = np.bincount(np.round(k).astype(int), minlength=11)
    assert len(counts) == 11  # 0..10 ms: GetInteger(0, 10) includes both ends
    # each value 1/11: 2000 expected, binomial sd sqrt(22000 * 1/11 * 10/11) = 42.6
    assert np.all(np.abs(counts - 2000) < 5 * 42.6)


def test_same_seed_same_sequence_and_bad_step_rejected() -> None:
    a = SteppedJitterSource(np.random.default_rng(3), 0.010, 0.001)
    b = SteppedJitterSource(np.random.default_rng(3), 0.010, 0.001)
    assert [a.draw() for _ in range(50)] == [b.draw() for _ in range(50)]
    with pytest.raises(ValueError):
        SteppedJitterSource(np.random.default_rng(3), 0.010, 0.0)
    with pytest.raises(InputError):
        config_from_dict({"nodes": 2, "link": {"jitter_max_s": 0.01, "jitter_step_s": 0.02}})
    # (found by the fuzz soak: a step of 1e-189 s made the integer draw overflow)
    with pytest.raises(InputError, match="jitter_step_s"):
        config_from_dict({"nodes": 2, "link": {"jitter_max_s": 0.01, "jitter_step_s": 1e-189}})


class Echo(Router):
    """Node 0 broadcasts at start without jitter; nodes 1 and 2 rebroadcast what they hear
    from node 0 with jitter (an RREQ flood's first hop). Everybody records what it hears."""

    def __init__(self, address: int, params) -> None:
        self.address = address
        self.stats = {}
        self.heard: list[tuple[float, int]] = []

    def start(self, now):
        return [SendControl(b"\x00" * 24, BROADCAST, 2, False)] if self.address == 0 else []

    def handle(self, now, event):
        if isinstance(event, ControlReceived):
            self.heard.append((now, event.sender))
            if event.sender == 0 and self.address != 0:
                return [SendControl(bytes([self.address]) * 24, BROADCAST, 1, True)]
        return []


def echo_run(seed: int, mac: str, step_s: float):
    # a triangle of 150 m sides: everybody hears everybody (no hidden terminal)
    xy = np.array([[0.0, 0.0], [150.0, 0.0], [75.0, 130.0]])
    cfg = config_from_dict(
        {
            "nodes": 3,
            "duration_s": 1.0,
            "seed": seed,
            "traffic": {"pairs": 0},
            "link": {"mac": mac, "jitter_step_s": step_s},
        }
    )
    return simulate(cfg, mobility=StaticMobility(xy, 1.0), router_factory=Echo)


def test_rebroadcast_leaves_a_whole_number_of_ms_after_reception() -> None:
    # ideal MAC: a frame is on the air access delay + preamble + bytes after it is queued
    airtime = 360e-6 + 192e-6 + 8 * (24 + 28 + 36) / 11e6
    seen = set()
    for seed in range(30):
        res = echo_run(seed, "ideal", 0.001)
        t_rx = res.routers[1].heard[0][0]  # node 1 hears node 0's frame
        t_echo = [t for t, s in res.routers[0].heard if s == 1][0]
        delay = t_echo - t_rx - airtime - 150.0 / 299_792_458.0
        k = delay / 0.001
        assert abs(k - round(k)) < 1e-6 and 0 <= round(k) <= 10
        seen.add(round(k))
    assert len(seen) >= 6  # not a constant


def test_whole_ms_draws_make_neighbours_rebroadcast_in_the_same_microsecond() -> None:
    # The property that matters under DCF: two neighbours that heard the same frame draw
    # the same whole millisecond with probability 1/11 and then send within the
    # difference of their propagation delays (< 1 us); a continuous draw does so with
    # probability ~2e-4 (1 us in 10 ms, twice). The ideal MAC (no carrier sense, no
    # collisions) shows the instants as drawn.
    def ties(step_s: float) -> int:
        n = 0
        for seed in range(120):
            heard = echo_run(seed, "ideal", step_s).routers[0].heard
            t = {s: t for t, s in heard}
            n += abs(t[1] - t[2]) < 1e-6
        return n

    # stepped: binomial(120, 1/11), mean 10.9, sd 3.2
    assert 4 <= ties(0.001) <= 20
    assert ties(0.0) == 0
