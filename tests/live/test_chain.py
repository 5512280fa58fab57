"""Static 5-node chain, nodes 200 m apart (range 250 m): ping over 4 hops, 20 s of CBR,
a capture that tshark dissects, and agreement with the simulator on the same chain."""

from __future__ import annotations

import threading
import typing

import pytest
from tests.live.conftest import needs_netns
from tests.live.icmp import ping
from tests.live.tshark import TSHARK, aodv_rows, malformed_count

pytestmark = needs_netns

CHAIN = [[200.0 * i, 0.0] for i in range(5)]


def chain_config(duration_s: float, flows=((0, 4),), protocol: str = "aodv"):
    from ugvnet.netsim.config import config_from_dict

    return config_from_dict(
        {
            "nodes": len(CHAIN),
            "duration_s": duration_s,
            "mobility": {"model": "static", "params": {"positions": CHAIN}},
            "protocol": {"name": protocol},
            "traffic": {"flows": [{"src": s, "dst": d} for s, d in flows]},
        }
    )


def ideal_mac() -> str:
    """The simulator's contention-free MAC: ``ideal`` after the link-layer rename, else
    ``none``."""
    from ugvnet.netsim.config import LinkConfig

    names = typing.get_args(LinkConfig.model_fields["mac"].annotation)
    return "ideal" if "ideal" in names else "none"


@pytest.mark.skipif(TSHARK is None, reason="tshark not installed")
def test_chain_ping_cbr_capture_and_simulator_agreement(tmp_path, run_id, clean_host):
    from ugvnet.live.emulate import Emulation, node_mac
    from ugvnet.netsim.simulation import simulate

    cfg = chain_config(21.0)  # CBR from 1 s to 21 s: 80 packets over 20 s
    pcap = tmp_path / "chain.pcapng"
    replies: list[tuple[int, int, float]] = []
    with Emulation(cfg, run_id=run_id, pcap=pcap) as emu:
        pinger = threading.Thread(
            target=lambda: replies.extend(ping(emu.node_ns(0), "10.0.0.5", 4, 0.5, 15.0))
        )
        pinger.start()
        m = emu.run()
        pinger.join()
    # ping: replies from node 4; TTL 64 - 3 intermediate nodes = 61 shows the 4 hops
    assert len(replies) == 4
    assert all(ttl == 61 for _, ttl, _ in replies)

    assert m["sent"] == 80
    assert m["pdr"] >= 0.99
    assert m["hops_histogram"] == {"4": m["received"]}
    assert m["live"]["ttl_hops_agree"]
    assert all(path == [0, 1, 2, 3, 4] for _, _, _, path in emu.deliveries)

    # capture: nothing malformed, every control packet the routers sent is in it
    assert malformed_count(pcap) == 0
    rows = aodv_rows(pcap)
    assert len(rows) == m["control_packets"]
    mac = {node_mac(i): i for i in range(5)}
    rreq_senders = {mac[r["eth_src"]] for r in rows if r["type"] == "1"}
    assert rreq_senders == {0, 1, 2, 3}  # the flood: the destination does not re-broadcast
    rrep_hops = {
        (mac[r["eth_src"]], mac[r["eth_dst"]])
        for r in rows
        if r["type"] == "2" and r["eth_dst"] != "ff:ff:ff:ff:ff:ff"
    }
    assert {(4, 3), (3, 2), (2, 1), (1, 0)} <= rrep_hops  # the RREP path back to the source

    # the simulator on the same chain and flow: same hop counts, PDR within 0.02
    sim_cfg = cfg.model_copy(update={"link": cfg.link.model_copy(update={"mac": ideal_mac()})})
    s = simulate(sim_cfg).metrics
    assert s["hops_histogram"] == {"4": s["received"]}
    assert abs(s["pdr"] - m["pdr"]) <= 0.02
