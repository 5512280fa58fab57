"""Optional ARP (RFC 826) in front of the MAC: request, reply, cache, waiting frames,
give-up; checked on the pcap (read by the tests' own reader) and the counters."""

import struct

import numpy as np
import pytest

from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate

from .fakes import StaticRouteRouter


def _run(tmp_path, spacing_m: float, mac: str, arp: dict | None, duration_s: float = 4.0):
    pcap = tmp_path / f"{mac}.pcap"
    cfg = config_from_dict(
        {
            "nodes": 2,
            "duration_s": duration_s,
            "link": {"mac": mac, "arp": arp or {"enabled": True}},
            "traffic": {"flows": [{"src": 0, "dst": 1}], "start_s": 1.0, "rate_pps": 4.0},
            "outputs": {"pcap": str(pcap)},
        }
    )
    mob = StaticMobility(np.array([[0.0, 0.0], [spacing_m, 0.0]]), duration_s)
    res = simulate(
        cfg,
        mobility=mob,
        router_factory=lambda a, p: StaticRouteRouter(a, {"next_hop": {(0, 1): 1}}),
    )
    return res, pcap.read_bytes()


def _ethertypes(pcap: bytes) -> list[tuple[bytes, bytes, int, bytes]]:
    """(dst MAC, src MAC, EtherType, body) of every record, in file order."""
    out, off = [], 24
    while off < len(pcap):
        _sec, _usec, incl, _orig = struct.unpack("<IIII", pcap[off : off + 16])
        rec = pcap[off + 16 : off + 16 + incl]
        out.append((rec[:6], rec[6:12], struct.unpack(">H", rec[12:14])[0], rec[14:]))
        off += 16 + incl
    return out


@pytest.mark.parametrize("mac", ["dcf", "ideal"])
def test_first_packet_waits_for_request_and_reply_then_the_cache_serves(tmp_path, mac) -> None:
    res, pcap = _run(tmp_path, 100.0, mac, None)
    records = _ethertypes(pcap)
    arp = [r for r in records if r[2] == 0x0806]
    assert len(arp) == 2  # one request, one reply; every later packet finds the cache
    request, reply = arp
    assert request[0] == b"\xff" * 6 and struct.unpack(">H", request[3][6:8])[0] == 1
    assert reply[0] == request[1] and struct.unpack(">H", reply[3][6:8])[0] == 2
    # RFC 826 fields: htype 1, ptype 0x0800, hlen 6, plen 4; target IP of the request is
    # node 1's address 10.0.0.2, the reply's sender hardware address is node 1's MAC
    assert request[3][:6] == b"\x00\x01\x08\x00\x06\x04"
    assert request[3][24:28] == bytes([10, 0, 0, 2])
    assert reply[3][8:14] == b"\x02\x00" + bytes([10, 0, 0, 2])
    # the first data record comes after the reply, and all 12 packets arrive
    first_ip = next(i for i, r in enumerate(records) if r[2] == 0x0800)
    assert first_ip > records.index(reply)
    assert res.metrics["pdr"] == 1.0
    link = res.metrics["link"]
    assert link["arp_requests"] == 1 and link["arp_replies"] == 1
    assert res.metrics["control_packets"] == 0  # ARP is not a routing message


def test_arp_is_off_by_default_and_changes_nothing_then(tmp_path) -> None:
    res, pcap = _run(tmp_path, 100.0, "dcf", {"enabled": False})
    assert all(r[2] == 0x0800 for r in _ethertypes(pcap))
    assert "arp_requests" not in res.metrics["link"]


def test_an_unanswered_request_is_repeated_then_the_waiting_frames_fail(tmp_path) -> None:
    # node 1 is out of range: 1 + max_retries requests, wait_reply_timeout_s apart; then
    # the waiting frames return to the router as LinkFailure (its drops: link_break)
    arp = {"enabled": True, "max_retries": 2, "wait_reply_timeout_s": 0.5, "pending_frames": 3}
    res, pcap = _run(tmp_path, 1000.0, "dcf", arp, duration_s=3.0)
    requests = [r for r in _ethertypes(pcap) if r[2] == 0x0806]
    link = res.metrics["link"]
    assert link["arp_replies"] == 0 and link["arp_failures"] >= 1
    # the first give-up after 3 requests; 4 pkt/s for 0.5 s x 3 waits: 3 wait, the rest of
    # that window (beyond pending_frames) is dropped at once
    assert len(requests) >= 3
    assert link["arp_pending_drops"] > 0
    assert res.metrics["drops"]["link_break"] == res.metrics["sent"] - res.metrics["pending_at_end"]
