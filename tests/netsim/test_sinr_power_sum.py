"""The SINR PHY's running interference sum stays equal to the plain sum of the frames on the
air, even after a very strong near frame leaves (no rounding residue above the noise)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.channel import build_channel
from ugvnet.netsim.config import ChannelConfig, PhyConfig
from ugvnet.netsim.phy.sinr import SinrPhy
from ugvnet.netsim.topology import PositionTable


def _phy(positions, bookkeeping):
    channel = build_channel(ChannelConfig.model_validate({"model": "rician", "k_factor": 0.0}))
    config = PhyConfig()
    topo = PositionTable(
        StaticMobility(np.asarray(positions, dtype=float), 10.0),
        10.0,
        0.1,
        SinrPhy.search_radius_m(channel, config),
    )
    return SinrPhy(topo, channel, config, np.random.default_rng(7), bookkeeping)


@pytest.mark.parametrize("bookkeeping", ["loop", "vector", "hybrid"])
def test_a_strong_frame_leaving_leaves_no_residue_in_the_interference_sum(bookkeeping) -> None:
    # node 0 listens; node 1 sits 3 cm away (tens of dB above everything else), the other
    # senders are a few hundred metres away, near the noise floor
    positions = [(0.0, 0.0), (0.0, 0.03125), (0.0, 196.0), (169.0, 258.0), (0.0, 373.0)]
    phy = _phy(positions, bookkeeping)
    weak = [phy.start(s, 0.0, 1.0, 1e6, None)[0] for s in (2, 3, 4)]
    strong, _ = phy.start(1, 0.1, 0.2, 1e6, None)
    phy.end(strong)

    def heard(sig) -> float:
        i = list(sig.receivers).index(0)
        return float(sig.power_mw[i])

    exact = math.fsum(heard(s) for s in weak)
    assert heard(strong) > 1e6 * exact  # the case that exposes cancellation
    heard_sum = phy.power_mw[0] + phy.power_comp_mw[0]
    assert math.isclose(heard_sum, exact, rel_tol=1e-12)  # plain subtraction: ~2e-7 off
    # every frame gone: nothing is heard at all
    for s in weak:
        phy.end(s)
    assert phy.power_mw[0] == 0.0 and phy.power_comp_mw[0] == 0.0
