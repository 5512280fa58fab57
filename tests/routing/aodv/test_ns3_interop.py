"""ugvnet's AODV codec against ns-3's AODV header classes, byte for byte (runs when the
optional ``ns3`` package, ``pip install 'ugvnet[ns3]'``, is installed).

ns-3 3.44 (``src/aodv/model/aodv-packet.h``) splits a message into a one-byte
``TypeHeader`` followed by ``RreqHeader`` / ``RrepHeader`` / ``RerrHeader`` /
``RrepAckHeader`` holding the rest. We build messages with those classes, serialize them
through an ``ns3::Packet`` and decode the bytes with :func:`ugvnet.routing.aodv.messages.decode`;
and we encode ugvnet messages and deserialize them with ns-3, comparing every field ns-3
exposes and, for the fields it keeps without getters (the RREQ's J and R flags, the RREP's
R flag), checking that ns-3 writes back exactly the bytes it read.

Known ns-3 deviation the tests pin: ns-3 3.44 writes and reads the RERR's N (no delete)
flag at bit 0x01 of the flags byte; RFC 3561 §5.3 (and ugvnet) put it at 0x80.

Known ns-3 property the tests state: ``RerrHeader`` keeps its unreachable destinations in a
``std::map`` keyed by address, so it serializes them in ascending address order and holds
each address once; ugvnet keeps the order it was given. Both are allowed by RFC 3561 §5.3.
"""

from __future__ import annotations

import importlib.util
from itertools import product
from pathlib import Path
from typing import Any

import pytest

from ugvnet.routing.aodv.messages import (
    Extension,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    decode,
    encode,
    is_hello,
    make_hello,
    node_to_ipv4,
    node_to_ipv4_int,
)

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("ns3") is None or importlib.util.find_spec("cppyy") is None,
    reason="ns-3 (the ns3 package with its cppyy bindings) not installed: "
    "pip install 'ugvnet[ns3]'",
)

_HELPERS = r"""
#include "ns3/aodv-packet.h"
#include "ns3/nstime.h"
#include "ns3/packet.h"
#include <vector>
namespace ugvnet_interop
{
// Packet bytes as unsigned ints (cppyy turns std::vector<uint8_t> into characters).
std::vector<unsigned int>
PacketBytes(ns3::Ptr<ns3::Packet> p)
{
    std::vector<uint8_t> b(p->GetSize());
    p->CopyData(b.data(), b.size());
    return std::vector<unsigned int>(b.begin(), b.end());
}

ns3::Ptr<ns3::Packet>
FromBytes(const std::vector<unsigned int>& v)
{
    std::vector<uint8_t> b(v.begin(), v.end());
    return ns3::Create<ns3::Packet>(b.data(), b.size());
}
} // namespace ugvnet_interop
"""


class Ns3:
    """The few ns-3 entry points the tests use, loaded once per session."""

    def __init__(self) -> None:
        import cppyy

        # Load only the libraries and the header the codec needs (a few seconds) rather
        # than ``from ns import ns``, which loads every ns-3 module (10-40 s).
        spec = importlib.util.find_spec("ns3")
        assert spec is not None and spec.submodule_search_locations
        root = Path(next(iter(spec.submodule_search_locations)))
        cppyy.add_include_path(str(root / "include"))
        for module in ("core", "network", "aodv"):
            (lib,) = (root / "lib64").glob(f"libns3*-{module}.so")
            cppyy.load_library(str(lib))
        cppyy.cppdef(_HELPERS)
        self.ns = cppyy.gbl.ns3
        self.std = cppyy.gbl.std
        self.aodv = self.ns.aodv
        self._h = cppyy.gbl.ugvnet_interop

    def addr(self, node: int) -> Any:
        return self.ns.Ipv4Address(node_to_ipv4(node))

    def serialize(self, kind: int, header: Any) -> bytes:
        """TypeHeader(kind) followed by ``header``, as ns-3 puts them in a packet."""
        packet = self.ns.Packet()
        packet.AddHeader(header)
        packet.AddHeader(self.aodv.TypeHeader(kind))
        return bytes(list(self._h.PacketBytes(packet)))

    def deserialize(self, data: bytes, header_cls: Any) -> tuple[int, Any, int]:
        """(message type, header of ``header_cls`` read after the TypeHeader, bytes left)."""
        packet = self._h.FromBytes(list(data))
        type_header = self.aodv.TypeHeader()
        assert packet.RemoveHeader(type_header) == 1
        assert type_header.IsValid()
        header = header_cls()
        read = packet.RemoveHeader(header)
        assert read == header.GetSerializedSize()
        return int(type_header.Get()), header, int(packet.GetSize())

    def reserialize(self, kind: int, header: Any) -> bytes:
        return self.serialize(kind, header)


@pytest.fixture(scope="module")
def ns3() -> Ns3:
    return Ns3()


def _node(ns3: Ns3, address: Any) -> int:
    return int(address.Get()) - node_to_ipv4_int(0)


# Boundary values of every numeric field (node 65533 is 10.0.255.254, the last address).
SEQS = (0, 1, 0x7FFFFFFF, 0xFFFFFFFF)
NODES = ((0, 1), (65533, 4), (300, 0))


# ----------------------------------------------------------------------------- ns-3 -> ugvnet
@pytest.mark.parametrize("j, r, g, d, u", list(product((False, True), repeat=5)))
def test_ns3_rreq_flags_decode(ns3: Ns3, j: bool, r: bool, g: bool, d: bool, u: bool) -> None:
    """Every J/R/G/D/U combination (J and R through ns-3's raw flags byte, as ns-3 has no
    setters for them) reaches ugvnet's decoder unchanged (RFC 3561 §5.1)."""
    header = ns3.aodv.RreqHeader(
        (0x80 if j else 0) | (0x40 if r else 0), 0, 3, 77, ns3.addr(9), 12, ns3.addr(2), 5
    )
    header.SetGratuitousRrep(g)
    header.SetDestinationOnly(d)
    header.SetUnknownSeqno(u)
    msg = decode(ns3.serialize(ns3.aodv.AODVTYPE_RREQ, header))
    assert msg == Rreq(
        rreq_id=77,
        dest=9,
        dest_seq=12,
        orig=2,
        orig_seq=5,
        hop_count=3,
        join=j,
        repair=r,
        gratuitous=g,
        destination_only=d,
        unknown_seq=u,
    )


@pytest.mark.parametrize("seq", SEQS)
@pytest.mark.parametrize("nodes", NODES)
@pytest.mark.parametrize("hops", (0, 1, 255))
def test_ns3_rreq_numbers_decode(ns3: Ns3, seq: int, nodes: tuple[int, int], hops: int) -> None:
    """Hop count, RREQ ID, addresses and both sequence numbers at their limits."""
    dest, orig = nodes
    header = ns3.aodv.RreqHeader(0, 0, hops, seq, ns3.addr(dest), seq, ns3.addr(orig), seq ^ 1)
    msg = decode(ns3.serialize(ns3.aodv.AODVTYPE_RREQ, header))
    assert msg == Rreq(seq, dest, seq, orig, seq ^ 1, hop_count=hops)


@pytest.mark.parametrize("ack", (False, True))
@pytest.mark.parametrize("prefix", (0, 1, 31))
@pytest.mark.parametrize("lifetime_ms", (0, 2000, 11200, 0xFFFFFFFF))
def test_ns3_rrep_decode(ns3: Ns3, ack: bool, prefix: int, lifetime_ms: int) -> None:
    """RREP (§5.2): A flag, prefix size, hop count and the lifetime in milliseconds."""
    header = ns3.aodv.RrepHeader(
        prefix, 4, ns3.addr(65533), 0xFFFFFFFF, ns3.addr(0), ns3.ns.MilliSeconds(lifetime_ms)
    )
    header.SetAckRequired(ack)
    msg = decode(ns3.serialize(ns3.aodv.AODVTYPE_RREP, header))
    assert msg == Rrep(
        dest=65533,
        dest_seq=0xFFFFFFFF,
        orig=0,
        lifetime_ms=lifetime_ms,
        hop_count=4,
        ack_required=ack,
        prefix_size=prefix,
    )


def test_ns3_hello_is_a_hello_for_ugvnet(ns3: Ns3) -> None:
    """ns-3's Hello (RrepHeader::SetHello, §6.9) is what ugvnet builds and recognises."""
    header = ns3.aodv.RrepHeader()
    header.SetHello(ns3.addr(6), 11, ns3.ns.MilliSeconds(2000))
    data = ns3.serialize(ns3.aodv.AODVTYPE_RREP, header)
    msg = decode(data)
    assert is_hello(msg, 6)
    assert msg == make_hello(6, seq=11, lifetime_ms=2000)
    assert encode(make_hello(6, seq=11, lifetime_ms=2000)) == data


@pytest.mark.parametrize(
    "pairs",
    [((5, 1),), ((65533, 0xFFFFFFFF), (0, 0)), tuple((n, 1000 + n) for n in range(40, 0, -3))],
)
def test_ns3_rerr_decode(ns3: Ns3, pairs: tuple[tuple[int, int], ...]) -> None:
    """RERR (§5.3): DestCount and every (address, sequence number) pair; ns-3 writes the
    pairs in ascending address order."""
    header = ns3.aodv.RerrHeader()
    for dest, seq in pairs:
        assert header.AddUnDestination(ns3.addr(dest), seq)
    msg = decode(ns3.serialize(ns3.aodv.AODVTYPE_RERR, header))
    assert msg == Rerr(unreachable=tuple(sorted(pairs)))


def test_ns3_rerr_no_delete_flag_is_not_at_the_rfc_bit(ns3: Ns3) -> None:
    """§5.3 draws N as the first bit after the Type octet (0x80 of byte 1, where ugvnet
    puts it). ns-3 3.44's ``RerrHeader::SetNoDelete`` sets 0x01 instead, a reserved bit
    that ugvnet (like any RFC reader) ignores; ns-3 in turn misses ugvnet's N. This pins the
    known ns-3 deviation: it fails, and should be revisited, if either side changes."""
    header = ns3.aodv.RerrHeader()
    header.AddUnDestination(ns3.addr(5), 1)
    header.SetNoDelete(True)
    data = ns3.serialize(ns3.aodv.AODVTYPE_RERR, header)
    assert data[1] == 0x01
    assert decode(data) == Rerr(unreachable=((5, 1),), no_delete=False)
    ours = encode(Rerr(unreachable=((5, 1),), no_delete=True))
    assert ours[1] == 0x80
    _, read, _ = ns3.deserialize(ours, ns3.aodv.RerrHeader)
    assert not read.GetNoDelete()


def test_ns3_rrep_ack_decode(ns3: Ns3) -> None:
    """RREP-ACK (§5.4): type 4 and one reserved byte."""
    data = ns3.serialize(ns3.aodv.AODVTYPE_RREP_ACK, ns3.aodv.RrepAckHeader())
    assert data == b"\x04\x00"
    assert decode(data) == RrepAck()


# ----------------------------------------------------------------------------- ugvnet -> ns-3
RREQS = [
    Rreq(rreq_id, dest, dseq, orig, oseq, hops, j, r, g, d, u)
    for (rreq_id, dseq, oseq), (dest, orig), hops, (j, r, g, d, u) in product(
        ((0, 0, 0), (0xFFFFFFFF, 0x80000000, 7)),
        NODES,
        (0, 255),
        [tuple(bool(k >> b & 1) for b in range(5)) for k in (0, 0b11111, 0b00101, 0b11010)],
    )
]


@pytest.mark.parametrize("msg", RREQS, ids=lambda m: f"id{m.rreq_id}-h{m.hop_count}")
def test_ugvnet_rreq_read_by_ns3(ns3: Ns3, msg: Rreq) -> None:
    """ns-3 reads every RREQ field of ugvnet's bytes and writes the same bytes back (which
    covers the J and R flags it keeps without getters)."""
    data = encode(msg)
    kind, h, left = ns3.deserialize(data, ns3.aodv.RreqHeader)
    assert (kind, left) == (ns3.aodv.AODVTYPE_RREQ, 0)
    assert h.GetId() == msg.rreq_id
    assert _node(ns3, h.GetDst()) == msg.dest
    assert h.GetDstSeqno() == msg.dest_seq
    assert _node(ns3, h.GetOrigin()) == msg.orig
    assert h.GetOriginSeqno() == msg.orig_seq
    assert h.GetHopCount() == msg.hop_count
    assert h.GetGratuitousRrep() == msg.gratuitous
    assert h.GetDestinationOnly() == msg.destination_only
    assert h.GetUnknownSeqno() == msg.unknown_seq
    assert ns3.reserialize(kind, h) == data


RREPS = [
    Rrep(dest, dseq, orig, life, hops, repair, ack, prefix)
    for (dest, orig), dseq, life, hops, repair, ack, prefix in product(
        NODES,
        (0, 0xFFFFFFFF),
        (0, 6000, 0xFFFFFFFF),
        (0, 17),
        (False, True),
        (False, True),
        (0, 31),
    )
]


@pytest.mark.parametrize("msg", RREPS)
def test_ugvnet_rrep_read_by_ns3(ns3: Ns3, msg: Rrep) -> None:
    """ns-3 reads every RREP field (A flag, prefix size, lifetime in ms) and writes the
    same bytes back (the R flag included)."""
    data = encode(msg)
    kind, h, left = ns3.deserialize(data, ns3.aodv.RrepHeader)
    assert (kind, left) == (ns3.aodv.AODVTYPE_RREP, 0)
    assert _node(ns3, h.GetDst()) == msg.dest
    assert h.GetDstSeqno() == msg.dest_seq
    assert _node(ns3, h.GetOrigin()) == msg.orig
    assert h.GetLifeTime().GetMilliSeconds() == msg.lifetime_ms
    assert h.GetHopCount() == msg.hop_count
    assert h.GetAckRequired() == msg.ack_required
    assert h.GetPrefixSize() == msg.prefix_size
    assert ns3.reserialize(kind, h) == data


def test_ugvnet_hello_read_by_ns3(ns3: Ns3) -> None:
    """ugvnet's Hello equals the header ns-3's SetHello builds for the same node."""
    data = encode(make_hello(65533, seq=0xFFFFFFFF, lifetime_ms=2000))
    kind, h, left = ns3.deserialize(data, ns3.aodv.RrepHeader)
    expected = ns3.aodv.RrepHeader()
    expected.SetHello(ns3.addr(65533), 0xFFFFFFFF, ns3.ns.MilliSeconds(2000))
    assert (kind, left) == (ns3.aodv.AODVTYPE_RREP, 0)
    assert h == expected


@pytest.mark.parametrize(
    "pairs",
    [((5, 1),), ((0, 0), (65533, 0xFFFFFFFF)), tuple((n, 7 * n) for n in range(1, 256))],
    ids=("one", "limits", "255"),
)
def test_ugvnet_rerr_read_by_ns3(ns3: Ns3, pairs: tuple[tuple[int, int], ...]) -> None:
    """ns-3 reads DestCount (up to 255) and every pair of ugvnet's RERR; for pairs in
    ascending address order it writes the same bytes back. (The N flag:
    test_ns3_rerr_no_delete_flag_is_not_at_the_rfc_bit.)"""
    msg = Rerr(unreachable=pairs)
    data = encode(msg)
    kind, h, left = ns3.deserialize(data, ns3.aodv.RerrHeader)
    assert (kind, left) == (ns3.aodv.AODVTYPE_RERR, 0)
    assert not h.GetNoDelete()
    assert h.GetDestCount() == len(pairs)
    assert ns3.reserialize(kind, h) == data
    got = []
    pair = ns3.std.pair["ns3::Ipv4Address", "unsigned int"]()
    while h.RemoveUnDestination(pair):
        got.append((_node(ns3, pair.first), int(pair.second)))
    assert got == list(pairs)


def test_ugvnet_rerr_any_order_read_by_ns3(ns3: Ns3) -> None:
    """Pairs in descending address order: ns-3 reads the same set (and re-sorts it)."""
    pairs = ((9, 1), (3, 2), (1, 3))
    kind, h, _ = ns3.deserialize(encode(Rerr(unreachable=pairs)), ns3.aodv.RerrHeader)
    assert h.GetDestCount() == 3
    assert decode(ns3.reserialize(kind, h)) == Rerr(unreachable=tuple(sorted(pairs)))


def test_ugvnet_rrep_ack_read_by_ns3(ns3: Ns3) -> None:
    kind, h, left = ns3.deserialize(encode(RrepAck()), ns3.aodv.RrepAckHeader)
    assert (kind, left) == (ns3.aodv.AODVTYPE_RREP_ACK, 0)
    assert h == ns3.aodv.RrepAckHeader()


@pytest.mark.parametrize(
    "msg, header",
    [
        (Rreq(1, 5, 0, 1, 4, extensions=(Extension(42, b"\x01\x02\x03"),)), "RreqHeader"),
        (Rrep(3, 1, 4, 100, extensions=(Extension(1, b"\x00\x00\x03\xe8"),)), "RrepHeader"),
    ],
)
def test_ugvnet_extensions_left_to_ns3(ns3: Ns3, msg: Rreq | Rrep, header: str) -> None:
    """§7 extensions follow the fixed part: ns-3 (which parses none) reads the fixed part
    correctly and leaves exactly the extension bytes in the packet."""
    data = encode(msg)
    _, h, left = ns3.deserialize(data, getattr(ns3.aodv, header))
    assert left == sum(2 + len(e.data) for e in msg.extensions)
    assert _node(ns3, h.GetDst()) == msg.dest
