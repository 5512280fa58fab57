"""A relay moves away (ns-2 trace): the upstream node finds the break by Hello loss, the
capture shows its RERR, and traffic resumes over the other path within 3 s."""

from __future__ import annotations

import pytest
from tests.live.conftest import needs_netns
from tests.live.tshark import TSHARK, aodv_rows

pytestmark = needs_netns

BREAK_S = 5.0
OUT_OF_RANGE_S = 0.4
# 0 - 1 - 2 - 3 on a line 200 m apart; node 4 arrives near 2 by 2 s (the other path
# 1 - 4 - 3, links of 233 m; out of everyone's range before 1.8 s, so the discovery at 1 s
# finds 0-1-2-3 only); at BREAK_S the relay 2 leaves at 500 m/s (out of range of 1, 3 and 4
# within 0.3 s).
TRACE = f"""
$node_(0) set X_ 0.0
$node_(0) set Y_ 500.0
$node_(1) set X_ 200.0
$node_(1) set Y_ 500.0
$node_(2) set X_ 400.0
$node_(2) set Y_ 500.0
$node_(3) set X_ 600.0
$node_(3) set Y_ 500.0
$node_(4) set X_ 400.0
$node_(4) set Y_ 1400.0
$ns_ at 0.0 "$node_(4) setdest 400.0 620.0 400.0"
$ns_ at {BREAK_S} "$node_(2) setdest 400.0 0.0 500.0"
"""


@pytest.mark.skipif(TSHARK is None, reason="tshark not installed")
def test_relay_moves_away_rerr_and_traffic_resumes(tmp_path, run_id, clean_host):
    from ugvnet.live.emulate import Emulation, node_mac
    from ugvnet.netsim.config import config_from_dict

    trace = tmp_path / "break.ns2"
    trace.write_text(TRACE)
    cfg = config_from_dict(
        {
            "nodes": 5,
            "duration_s": 9.5,
            "mobility": {"model": "trace", "params": {"path": str(trace)}},
            "traffic": {"flows": [{"src": 0, "dst": 3}], "rate_pps": 10.0},
        }
    )
    pcap = tmp_path / "break.pcapng"
    with Emulation(cfg, run_id=run_id, pcap=pcap) as emu:
        m = emu.run()
    paths = {tuple(p) for _, created, _, p in emu.deliveries if created < BREAK_S}
    assert paths == {(0, 1, 2, 3)}  # the only path before the break
    # the relay is out of range 0.3 s after BREAK_S (plus one 0.1 s link update)
    late = [(c, rx, p) for _, c, rx, p in emu.deliveries if c > BREAK_S + OUT_OF_RANGE_S]
    assert late and all(p == [0, 1, 4, 3] for _, _, p in late)
    # resumes within 3 s: the first packet over the new path arrives < 3 s after the break
    assert min(rx for _, rx, _ in late) - BREAK_S < 3.0
    # after that nothing is lost any more
    resumed = min(created for created, _, _ in late)
    after = [g for g in range(m["sent"]) if 1.0 + g / 10.0 > resumed + 0.2]
    got = {uid for uid, *_ in emu.deliveries}
    assert all(uid in got for uid in after)

    rows = aodv_rows(pcap)
    mac = {node_mac(i): i for i in range(5)}
    t_break = emu.t0_wall + BREAK_S
    rerrs = [r for r in rows if r["type"] == "3" and float(r["t"]) > t_break]
    assert any(mac[r["eth_src"]] == 1 for r in rerrs)  # node 1 reports the lost link to 2
    assert m["route_discoveries"] >= 2
