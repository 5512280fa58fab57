"""The SINR PHY's bookkeepings (plain-Python loop, vectorised, and on the Rician channel
hybrid) give the same bits: random frame sequences leave the same state and decisions after
every call, and the same run under each has identical metrics and pcap bytes, on both
channels, with capture and RTS/CTS on so that every branch of the reception rule is taken."""

import json
import struct
from fractions import Fraction

import numpy as np
import pytest

import ugvnet.netsim.phy.sinr as sinr
from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.channel import build_channel
from ugvnet.netsim.config import ChannelConfig, PhyConfig, config_from_dict
from ugvnet.netsim.simulation import simulate
from ugvnet.netsim.topology import PositionTable

#: Capture on; and the same with energy detection below the preamble minimum and preamble
#: CCA above it, so that frames too weak to lock onto still turn a receiver busy, and
#: receivers that lock onto a frame need not turn busy (the loop's early exit for weak
#: receivers must keep both).
PHYS = (
    {"capture_margin_db": 4.0},
    {
        "capture_margin_db": 4.0,
        "cca_ed_dbm": -90.0,
        "preamble_min_dbm": -80.0,
        "cca_preamble_dbm": -78.0,
    },
)


_INIT = sinr.SinrPhy.__init__


def _run(
    tmp_path, monkeypatch, channel: dict, bookkeeping: str, phy: dict = PHYS[0]
) -> tuple[str, bytes, dict]:
    chosen = []

    def forced(self, *args, **kwargs):
        _INIT(self, *args, **kwargs, bookkeeping=bookkeeping)
        chosen.append(self.bookkeeping)

    monkeypatch.setattr(sinr.SinrPhy, "__init__", forced)
    pcap = tmp_path / f"{bookkeeping}.pcap"
    cfg = config_from_dict(
        {
            "nodes": 24,
            "duration_s": 10.0,
            "seed": 5,
            "area": {"width_m": 700.0, "height_m": 500.0},
            "channel": channel,
            "link": {
                "mac": "dcf",
                "dcf": {"rts_threshold_bytes": 300},
                "phy": phy,
            },
            "traffic": {"pairs": 3, "rate_pps": 20.0},
            "protocol": {"name": "aodv", "params": {"hello_mode": "all"}},
            "outputs": {"pcap": str(pcap)},
        }
    )
    m = dict(simulate(cfg).metrics)
    for key in ("wall_s", "events_per_s"):
        m.pop(key)
    (which,) = chosen
    return which, pcap.read_bytes(), m


@pytest.mark.parametrize(
    ("channel", "phy", "other"),
    [
        ({"model": "unit-disk"}, PHYS[0], "vector"),
        ({"model": "rician", "k_factor": 2.0}, PHYS[0], "vector"),
        ({"model": "rician", "k_factor": 2.0}, PHYS[0], "hybrid"),
        ({"model": "rician", "k_factor": 2.0}, PHYS[1], "hybrid"),
    ],
)
def test_array_bookkeepings_give_the_loops_runs(tmp_path, monkeypatch, channel, phy, other):
    loop = _run(tmp_path, monkeypatch, channel, "loop", phy)
    arrays = _run(tmp_path, monkeypatch, channel, other, phy)
    assert (loop[0], arrays[0]) == ("loop", other)
    assert loop[1] == arrays[1] and len(loop[1]) > 24
    assert json.dumps(loop[2], sort_keys=True) == json.dumps(arrays[2], sort_keys=True)
    link = loop[2]["link"]
    # the exchanges that exercise the rule: errors, abandoned receptions, RTS/CTS
    assert link["receptions_errored"] > 0 and link["receptions_abandoned"] > 0
    assert link["cts_sent"] > 0


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _neumaier_error(a: float, b: float, s: float) -> float:
    """The scalar code's compensation term for ``s = a + b`` (its two branches)."""
    return (a - s) + b if abs(a) >= abs(b) else (b - s) + a


#: sums (old + delta) the compensated sums meet, and ones that stress them: exact and
#: inexact, equal and opposite magnitudes, signed zeros, a negative running sum (rounding
#: can leave one), huge against tiny, subnormals
_EDGE = [0.0, -0.0, 1.0, -1.0, 3.0, 1.0 + 2.0**-52, 2.0**-53, 1e-300, 5e-324, -5e-324]
_EDGE += [2.2250738585072014e-308, 1e16, -1e16, 1e-9, 3.1e-12, 7.0e-17, -7.0e-17, 0.1, 1 / 3]


def test_rounding_error_is_the_exact_error_and_the_scalar_codes_bits() -> None:
    rng = np.random.default_rng(11)
    # random powers over 30 decades, both signs (a frame leaving subtracts its power)
    wide = rng.choice([-1.0, 1.0], 4000) * 10.0 ** rng.uniform(-25.0, 5.0, 4000)
    a = np.array([x for x in _EDGE for _ in _EDGE] + wide[:2000].tolist())
    b = np.array([y for _ in _EDGE for y in _EDGE] + wide[2000:].tolist())
    s = a + b
    got = sinr._rounding_error(a, b, s)
    for ai, bi, si, gi in zip(a.tolist(), b.tolist(), s.tolist(), got.tolist(), strict=True):
        # the error is exact (independent check in rational arithmetic) ...
        assert Fraction(gi) == Fraction(ai) + Fraction(bi) - Fraction(si)
        # ... and the very bits the scalar branches give (signed zeros included)
        assert _bits(gi) == _bits(_neumaier_error(ai, bi, si)), (ai, bi)


def _random_frames(bookkeeping: str, seed: int, phy: dict, k_factor: float) -> list:
    """Random overlapping frames from random senders among 70 static nodes in 2000 m x
    1500 m (Rician: a frame reaches most of them); everything the PHY returns and all of its
    per-node state after every call (floats as bits)."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform((0.0, 0.0), (2000.0, 1500.0), size=(70, 2))
    # a tight cluster, so that receivers get frames strong enough to capture
    positions[:8] = rng.uniform((900.0, 700.0), (960.0, 760.0), size=(8, 2))
    channel = build_channel(ChannelConfig.model_validate({"model": "rician", "k_factor": k_factor}))
    config = PhyConfig.model_validate(phy)
    reach = sinr.SinrPhy.search_radius_m(channel, config)
    topo = PositionTable(StaticMobility(positions, 1e6), 1e6, 1.0, reach)
    p = sinr.SinrPhy(topo, channel, config, np.random.default_rng(seed + 1), bookkeeping)
    events = np.random.default_rng(seed + 2)
    on_air: list = []
    seen: list = []
    t = 0.0
    for _ in range(600):
        if on_air and (events.random() < 0.45 or len(on_air) > 10):
            sig = on_air.pop(int(events.integers(len(on_air))))
            seen.append(("end", sig.serial, p.end(sig)))
        else:
            # the cluster sends most, so its members often start while decoding (half duplex)
            sender = int(events.integers(8) if events.random() < 0.6 else events.integers(70))
            rate = float(events.choice([1e6, 2e6, 5.5e6, 11e6]))
            sig, busy = p.start(sender, t, t + float(events.uniform(1e-4, 3e-3)), rate, None)
            on_air.append(sig)
            seen.append(("start", sig.serial, busy))
        t += float(events.uniform(0.0, 6e-4))
        seen.append(
            (
                np.asarray(p.power_mw, dtype=float).tobytes(),
                np.asarray(p.power_comp_mw, dtype=float).tobytes(),
                [int(x) for x in p.n_signals],
                [int(x) for x in p.lock],
                np.asarray(p.lock_mw, dtype=float).tobytes(),
                [bool(x) for x in p.lock_ok],
                np.asarray(p.cca_until, dtype=float).tobytes(),
                np.asarray(p.tx_until, dtype=float).tobytes(),
                p.lost,
            )
        )
    return seen


@pytest.mark.parametrize("k_factor", [0.0, 6.0])
@pytest.mark.parametrize("phy", PHYS)
def test_hybrid_and_vectorised_match_the_loop_after_every_frame(phy, k_factor) -> None:
    loop = _random_frames("loop", 3, phy, k_factor)
    for other in ("hybrid", "vector"):
        assert _random_frames(other, 3, phy, k_factor) == loop, other
    # the sequence takes the rule's branches: decodes, errors, busy media, losses beyond
    # the errored (half duplex, capture), nodes still decoding between frames
    ends = [x[2] for x in loop if x[0] == "end"]
    assert sum(len(d) for d, _ in ends) > 50 and sum(len(e) for _, e in ends) > 20
    assert sum(len(x[2]) for x in loop if x[0] == "start") > 500
    assert loop[-1][8] > sum(len(e) for _, e in ends)
    assert max(sum(r >= 0 for r in x[3]) for x in loop[1::2]) >= 5


def test_auto_picks_by_channel_and_nodes_reached() -> None:
    # in 2000 m x 1500 m a node reaches about 16 others within the unit disk's 250 m at 250
    # nodes, about 230 within the Rician reach (1.3 km), and about 40 of those at 50 nodes;
    # 250 nodes in 400 m x 300 m all reach each other on the unit disk
    picked = {}
    for model, n, side in (
        ("unit-disk", 250, 2000.0),
        ("unit-disk", 250, 400.0),
        ("rician", 250, 2000.0),
        ("rician", 50, 2000.0),
    ):
        rng = np.random.default_rng(3)
        positions = rng.uniform((0, 0), (side, 0.75 * side), size=(n, 2))
        channel = build_channel(ChannelConfig.model_validate({"model": model}))
        reach = sinr.SinrPhy.search_radius_m(channel, PhyConfig())
        topo = PositionTable(StaticMobility(positions, 10.0), 10.0, 0.1, reach)
        phy = sinr.SinrPhy(topo, channel, PhyConfig(), np.random.default_rng(1))
        picked[model, n, side] = phy.bookkeeping
    assert picked == {
        ("unit-disk", 250, 2000.0): "loop",
        ("unit-disk", 250, 400.0): "vector",
        ("rician", 250, 2000.0): "hybrid",
        ("rician", 50, 2000.0): "loop",
    }


def test_the_hybrid_bookkeeping_is_refused_on_the_unit_disk() -> None:
    channel = build_channel(ChannelConfig.model_validate({"model": "unit-disk"}))
    topo = PositionTable(StaticMobility(np.zeros((3, 2)), 10.0), 10.0, 0.1, 250.0)
    with pytest.raises(ValueError, match="Rician"):
        sinr.SinrPhy(topo, channel, PhyConfig(), np.random.default_rng(1), "hybrid")
