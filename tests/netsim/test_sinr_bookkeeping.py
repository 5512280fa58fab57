"""The SINR PHY's two bookkeepings (plain-Python loop, vectorised) give the same bits: the
same run under each has identical metrics and pcap bytes, on both channels, with capture
and RTS/CTS on so that every branch of the reception rule is taken."""

import json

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


def _run(
    tmp_path, monkeypatch, channel: dict, min_receivers: int, phy: dict = PHYS[0]
) -> tuple[str, bytes, dict]:
    chosen = []
    init = sinr.SinrPhy.__init__

    def spy(self, *args, **kwargs):
        init(self, *args, **kwargs)
        chosen.append(self.bookkeeping)

    monkeypatch.setattr(sinr, "VECTOR_MIN_RECEIVERS", min_receivers)
    monkeypatch.setattr(sinr.SinrPhy, "__init__", spy)
    pcap = tmp_path / f"{min_receivers}.pcap"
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
    ("channel", "phy"),
    [
        ({"model": "unit-disk"}, PHYS[0]),
        ({"model": "rician", "k_factor": 2.0}, PHYS[0]),
        ({"model": "rician", "k_factor": 2.0}, PHYS[1]),
    ],
)
def test_loop_and_vectorised_bookkeeping_give_identical_runs(tmp_path, monkeypatch, channel, phy):
    loop = _run(tmp_path, monkeypatch, channel, 10**9, phy)
    vector = _run(tmp_path, monkeypatch, channel, 0, phy)
    assert (loop[0], vector[0]) == ("loop", "vector")
    assert loop[1] == vector[1] and len(loop[1]) > 24
    assert json.dumps(loop[2], sort_keys=True) == json.dumps(vector[2], sort_keys=True)
    link = loop[2]["link"]
    # the exchanges that exercise the rule: errors, abandoned receptions, RTS/CTS
    assert link["receptions_errored"] > 0 and link["receptions_abandoned"] > 0
    assert link["cts_sent"] > 0


def test_auto_picks_the_loop_for_the_unit_disk_and_vectors_for_rician_reach() -> None:
    # 250 nodes in 2000 m x 1500 m: about 16 within the unit disk's 250 m of a node, about
    # 230 within the Rician reach (1.3 km)
    rng = np.random.default_rng(3)
    positions = rng.uniform((0, 0), (2000, 1500), size=(250, 2))
    picked = {}
    for model in ("unit-disk", "rician"):
        channel = build_channel(ChannelConfig.model_validate({"model": model}))
        reach = sinr.SinrPhy.search_radius_m(channel, PhyConfig())
        topo = PositionTable(StaticMobility(positions, 10.0), 10.0, 0.1, reach)
        phy = sinr.SinrPhy(topo, channel, PhyConfig(), np.random.default_rng(1))
        picked[model] = phy.bookkeeping
    assert picked == {"unit-disk": "loop", "rician": "vector"}
