"""Wireshark's AODV dissector reads our bytes as we meant them (runs when tshark exists).

Each message goes into a minimal pcap (Ethernet + IPv4 + UDP/654, written here so the
check does not depend on the simulator) and tshark's fields are compared with the message.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from ugvnet.routing.aodv.messages import (
    UNSPECIFIED,
    Extension,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    encode,
    make_hello,
    node_to_ipv4,
    node_to_ipv4_int,
)
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import ControlReceived, SendControl

pytestmark = pytest.mark.skipif(shutil.which("tshark") is None, reason="tshark not installed")

PI_WARN = 0x00600000  # Wireshark's expert severity "warning"

MESSAGES = [
    Rreq(7, dest=300, dest_seq=9, orig=0, orig_seq=3, hop_count=2, gratuitous=True),
    Rreq(8, dest=5, dest_seq=0, orig=1, orig_seq=4, unknown_seq=True, destination_only=True),
    Rreq(9, dest=5, dest_seq=0, orig=1, orig_seq=5, extensions=(Extension(42, b"\x01\x02\x03"),)),
    Rrep(dest=300, dest_seq=10, orig=0, lifetime_ms=6000, hop_count=4, ack_required=True),
    Rrep(
        dest=3, dest_seq=1, orig=4, lifetime_ms=100, extensions=(Extension(1, b"\x00\x00\x03\xe8"),)
    ),
    make_hello(6, seq=11, lifetime_ms=2000),
    Rerr(((300, 12), (5, 13))),
    Rerr(((7, 1),), no_delete=True),
    RrepAck(),
]


def _udp_frame(src: int, payload: bytes, ttl: int = 1) -> bytes:
    dst_ip, src_ip = 0xFFFFFFFF, node_to_ipv4_int(src)
    ip = struct.pack(">BBHHHBBHII", 0x45, 0, 28 + len(payload), 0, 0, ttl, 17, 0, src_ip, dst_ip)
    words = struct.unpack(">10H", ip)
    total = sum(words)
    while total >> 16:
        total = (total & 0xFFFF) + (total >> 16)
    ip = ip[:10] + struct.pack(">H", ~total & 0xFFFF) + ip[12:]
    udp = struct.pack(">HHHH", 654, 654, 8 + len(payload), 0)
    return b"\xff" * 6 + b"\x02\x00\x0a\x00\x00\x01" + b"\x08\x00" + ip + udp + payload


def _tshark(path: Path, fields: list[str]) -> list[list[str]]:
    cmd = ["tshark", "-r", str(path), "-T", "fields", "-E", "separator=|", "-E", "occurrence=a"]
    for f in fields:
        cmd += ["-e", f]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=120).stdout
    return [line.split("|") for line in out.splitlines()]


def test_tshark_dissects_every_message_type_without_malformed_packets(tmp_path: Path) -> None:
    path = tmp_path / "aodv.pcap"
    with path.open("wb") as fh:
        fh.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
        for k, msg in enumerate(MESSAGES):
            frame = _udp_frame(0, encode(msg))
            fh.write(struct.pack("<IIII", k, 0, len(frame), len(frame)) + frame)
    fields = [
        "aodv.type",
        "aodv.hopcount",
        "aodv.dest_ip",
        "aodv.dest_seqno",
        "aodv.orig_ip",
        "aodv.orig_seqno",
        "aodv.rreq_id",
        "aodv.lifetime",
        "aodv.unreach_dest_ip",
        "aodv.ext_type",
        "aodv.flags.rreq_unknown",
        "aodv.flags.rrep_ack",
        "_ws.malformed",
        "_ws.expert.severity",
    ]
    rows = _tshark(path, fields)
    assert len(rows) == len(MESSAGES)
    for msg, row in zip(MESSAGES, rows, strict=True):
        got = dict(zip(fields, row, strict=True))
        assert got["_ws.malformed"] == "", (msg, got)
        # expert infos below "warning" only (the IP layer notes TTL 1 of broadcasts)
        severities = [int(x) for x in got["_ws.expert.severity"].split(",") if x]
        assert all(sev < PI_WARN for sev in severities), (msg, got)
        kind = {Rreq: "1", Rrep: "2", Rerr: "3", RrepAck: "4"}[type(msg)]
        assert got["aodv.type"] == kind
        if isinstance(msg, Rreq):
            assert got["aodv.rreq_id"] == str(msg.rreq_id)
            assert got["aodv.dest_ip"] == node_to_ipv4(msg.dest)
            assert got["aodv.orig_seqno"] == str(msg.orig_seq)
            assert got["aodv.flags.rreq_unknown"] == ("1" if msg.unknown_seq else "0")
        if isinstance(msg, Rrep):
            assert got["aodv.dest_ip"] == node_to_ipv4(msg.dest)
            assert got["aodv.orig_ip"] == node_to_ipv4(msg.orig)
            assert got["aodv.dest_seqno"] == str(msg.dest_seq)
            assert got["aodv.hopcount"] == str(msg.hop_count)
            assert got["aodv.flags.rrep_ack"] == ("1" if msg.ack_required else "0")
        if isinstance(msg, Rerr):
            assert got["aodv.unreach_dest_ip"].split(",") == [
                node_to_ipv4(d) for d, _ in msg.unreachable
            ]
        if isinstance(msg, Rreq | Rrep) and msg.extensions:
            assert got["aodv.ext_type"].split(",") == [str(e.type) for e in msg.extensions]


# ------------------------------------------------------------------ field by field (issue 13)
RREQ_FLAGS = ("join", "repair", "gratuitous", "destination_only", "unknown_seq")
TSHARK_RREQ_FLAG = {
    "join": "aodv.flags.rreq_join",
    "repair": "aodv.flags.rreq_repair",
    "gratuitous": "aodv.flags.rreq_gratuitous",
    "destination_only": "aodv.flags.rreq_destinationonly",
    "unknown_seq": "aodv.flags.rreq_unknown",
}
FIELD_MESSAGES = [
    *(
        Rreq(
            100 + k,
            dest=20 + k,
            dest_seq=k,
            orig=k,
            orig_seq=0xFFFFFFFF - k,
            hop_count=k,
            **{f: True},
        )
        for k, f in enumerate(RREQ_FLAGS)
    ),
    Rreq(
        7,
        dest=300,
        dest_seq=9,
        orig=0,
        orig_seq=3,
        hop_count=254,
        **dict.fromkeys(RREQ_FLAGS, True),
    ),
    Rreq(
        8,
        dest=5,
        dest_seq=1,
        orig=1,
        orig_seq=4,
        extensions=(Extension(42, b"abc"), Extension(7, b"z")),
    ),
    Rrep(dest=300, dest_seq=10, orig=0, lifetime_ms=11200, hop_count=4, ack_required=True),
    Rrep(dest=3, dest_seq=1, orig=4, lifetime_ms=100, repair=True, prefix_size=24, hop_count=9),
    make_hello(6, seq=11, lifetime_ms=2000),
    Rrep(dest=6, dest_seq=12, orig=UNSPECIFIED, lifetime_ms=2000),  # INET-style Hello
    Rerr(((300, 12), (5, 13), (7, 0xFFFFFFFF)), no_delete=True),
    Rerr(((9, 1),)),
    RrepAck(),
]
FIELDS = [
    "aodv.type",
    *TSHARK_RREQ_FLAG.values(),
    "aodv.flags.rrep_repair",
    "aodv.flags.rrep_ack",
    "aodv.flags.rerr_nodelete",
    "aodv.prefix_sz",
    "aodv.hopcount",
    "aodv.rreq_id",
    "aodv.dest_ip",
    "aodv.dest_seqno",
    "aodv.orig_ip",
    "aodv.orig_seqno",
    "aodv.lifetime",
    "aodv.destcount",
    "aodv.unreach_dest_ip",
    "aodv.ext_type",
    "aodv.ext_length",
    "_ws.malformed",
]


def _flag(value: str) -> bool:
    return value in ("1", "True")


def _ip(node: int) -> str:
    return "0.0.0.0" if node == UNSPECIFIED else node_to_ipv4(node)


def test_tshark_reads_every_field_of_every_message_type(tmp_path: Path) -> None:
    path = tmp_path / "fields.pcap"
    with path.open("wb") as fh:
        fh.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
        for k, msg in enumerate(FIELD_MESSAGES):
            frame = _udp_frame(0, encode(msg))
            fh.write(struct.pack("<IIII", k, 0, len(frame), len(frame)) + frame)
    rows = _tshark(path, FIELDS)
    assert len(rows) == len(FIELD_MESSAGES)
    for msg, row in zip(FIELD_MESSAGES, rows, strict=True):
        got = dict(zip(FIELDS, row, strict=True))
        assert got["_ws.malformed"] == "", (msg, got)
        if isinstance(msg, Rreq):
            assert got["aodv.type"] == "1"
            for name, field in TSHARK_RREQ_FLAG.items():
                assert _flag(got[field]) == getattr(msg, name), (msg, name, got)
            assert int(got["aodv.hopcount"]) == msg.hop_count
            assert int(got["aodv.rreq_id"]) == msg.rreq_id
            assert got["aodv.dest_ip"] == node_to_ipv4(msg.dest)
            assert int(got["aodv.dest_seqno"]) == msg.dest_seq
            assert got["aodv.orig_ip"] == node_to_ipv4(msg.orig)
            assert int(got["aodv.orig_seqno"]) == msg.orig_seq
        elif isinstance(msg, Rrep):
            assert got["aodv.type"] == "2"
            assert _flag(got["aodv.flags.rrep_repair"]) == msg.repair
            assert _flag(got["aodv.flags.rrep_ack"]) == msg.ack_required
            assert int(got["aodv.prefix_sz"]) == msg.prefix_size
            assert int(got["aodv.hopcount"]) == msg.hop_count
            assert got["aodv.dest_ip"] == node_to_ipv4(msg.dest)
            assert int(got["aodv.dest_seqno"]) == msg.dest_seq
            assert got["aodv.orig_ip"] == _ip(msg.orig)
            assert int(got["aodv.lifetime"]) == msg.lifetime_ms
        elif isinstance(msg, Rerr):
            assert got["aodv.type"] == "3"
            assert _flag(got["aodv.flags.rerr_nodelete"]) == msg.no_delete
            assert int(got["aodv.destcount"]) == len(msg.unreachable)
            assert got["aodv.unreach_dest_ip"].split(",") == [
                node_to_ipv4(d) for d, _ in msg.unreachable
            ]
            # Wireshark files each unreachable destination's number under aodv.dest_seqno
            assert [int(x) for x in got["aodv.dest_seqno"].split(",")] == [
                s for _, s in msg.unreachable
            ]
        else:
            assert got["aodv.type"] == "4"
        if isinstance(msg, Rreq | Rrep) and msg.extensions:
            assert got["aodv.ext_type"].split(",") == [str(e.type) for e in msg.extensions]
            assert got["aodv.ext_length"].split(",") == [str(len(e.data)) for e in msg.extensions]


def test_tshark_sees_a_forwarded_rrep_with_a_forwardable_ip_ttl(tmp_path: Path) -> None:
    """The RREP of a destination 3 hops from the originator leaves with IP TTL 3 (ns-3 drops an
    RREP it must forward when the TTL is below 2); tshark reads that TTL from our bytes."""
    r = AodvRouter(5)
    req = Rreq(1, dest=5, dest_seq=0, orig=0, orig_seq=3, hop_count=2, unknown_seq=True)
    (act,) = [
        a for a in r.handle(0.0, ControlReceived(encode(req), 4, 30)) if isinstance(a, SendControl)
    ]
    path = tmp_path / "ttl.pcap"
    frame = _udp_frame(5, act.payload, ttl=act.ttl)
    with path.open("wb") as fh:
        fh.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
        fh.write(struct.pack("<IIII", 0, 0, len(frame), len(frame)) + frame)
    ((ttl, kind, orig),) = _tshark(path, ["ip.ttl", "aodv.type", "aodv.orig_ip"])
    assert (int(ttl), kind, orig) == (3, "2", node_to_ipv4(0))
