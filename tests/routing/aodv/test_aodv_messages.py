"""RFC 3561 codec: exact layouts, round trips for every message type, clear rejections."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ugvnet.routing.aodv.messages import (
    MAX_NODE_INDEX,
    UNSPECIFIED,
    Extension,
    InvalidField,
    MessageError,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    TrailingBytes,
    TruncatedMessage,
    UnknownMessageType,
    decode,
    encode,
    ipv4_to_node,
    is_hello,
    make_hello,
    node_to_ipv4,
    peek_rreq_key,
)
from ugvnet.routing.base import BROADCAST

nodes = st.integers(0, MAX_NODE_INDEX)
seqs = st.integers(0, 2**32 - 1)
extensions = st.lists(
    st.builds(Extension, st.integers(1, 255), st.binary(min_size=0, max_size=40)), max_size=3
).map(tuple)

rreqs = st.builds(
    Rreq,
    rreq_id=seqs,
    dest=nodes,
    dest_seq=seqs,
    orig=nodes,
    orig_seq=seqs,
    hop_count=st.integers(0, 255),
    join=st.booleans(),
    repair=st.booleans(),
    gratuitous=st.booleans(),
    destination_only=st.booleans(),
    unknown_seq=st.booleans(),
    extensions=extensions,
)
rreps = st.builds(
    Rrep,
    dest=nodes,
    dest_seq=seqs,
    orig=st.one_of(nodes, st.just(UNSPECIFIED)),  # 0.0.0.0: INET's Hello originator
    lifetime_ms=seqs,
    hop_count=st.integers(0, 255),
    repair=st.booleans(),
    ack_required=st.booleans(),
    prefix_size=st.integers(0, 31),
    extensions=extensions,
)
rerrs = st.builds(
    Rerr,
    unreachable=st.lists(st.tuples(nodes, seqs), min_size=1, max_size=20).map(tuple),
    no_delete=st.booleans(),
    extensions=extensions,
)
acks = st.builds(RrepAck, extensions=extensions)
messages = st.one_of(rreqs, rreps, rerrs, acks)


@settings(max_examples=200, deadline=None)
@given(messages)
def test_every_message_type_round_trips(msg) -> None:
    assert decode(encode(msg)) == msg


@settings(max_examples=100, deadline=None)
@given(messages)
def test_every_strict_prefix_is_rejected_as_malformed(msg) -> None:
    raw = encode(msg)
    fixed = {Rreq: 24, Rrep: 20, RrepAck: 2}.get(
        type(msg), 4 + 8 * len(getattr(msg, "unreachable", ()))
    )
    for cut in range(len(raw)):
        if cut >= fixed and _is_extension_boundary(raw, fixed, cut):
            continue  # a prefix ending on an extension boundary is a valid, shorter message
        with pytest.raises(MessageError):
            decode(raw[:cut])


def _is_extension_boundary(raw: bytes, offset: int, cut: int) -> bool:
    while offset < cut:
        offset += 2 + raw[offset + 1]
    return offset == cut


def test_fixed_sizes_match_rfc() -> None:
    assert len(encode(Rreq(1, 2, 3, 4, 5))) == 24
    assert len(encode(Rrep(1, 2, 3, 4))) == 20
    assert len(encode(Rerr(((1, 2), (3, 4))))) == 4 + 2 * 8
    assert len(encode(RrepAck())) == 2


def test_rreq_layout_against_hand_packed_bytes() -> None:
    msg = Rreq(
        rreq_id=7,
        dest=4,
        dest_seq=9,
        orig=0,
        orig_seq=3,
        hop_count=2,
        join=True,
        gratuitous=True,
        unknown_seq=True,
    )
    # J=0x80, G=0x20, U=0x08; 10.0.0.5 = node 4, 10.0.0.1 = node 0
    expected = struct.pack(
        ">BBBBIIIII", 1, 0x80 | 0x20 | 0x08, 0, 2, 7, 0x0A000005, 9, 0x0A000001, 3
    )
    assert encode(msg) == expected


def test_rrep_and_rerr_layout_against_hand_packed_bytes() -> None:
    rrep = Rrep(
        dest=1, dest_seq=5, orig=2, lifetime_ms=6000, hop_count=3, ack_required=True, prefix_size=24
    )
    assert encode(rrep) == struct.pack(">BBBBIIII", 2, 0x40, 24, 3, 0x0A000002, 5, 0x0A000003, 6000)
    rerr = Rerr(((9, 11),), no_delete=True)
    assert encode(rerr) == struct.pack(">BBBBII", 3, 0x80, 0, 1, 0x0A00000A, 11)
    assert encode(RrepAck()) == b"\x04\x00"


def test_extensions_follow_the_message_as_type_length_data() -> None:
    msg = Rrep(1, 2, 3, 4, extensions=(Extension(200, b"\x01\x02\x03"), Extension(5, b"z")))
    raw = encode(msg)
    assert raw[20:] == b"\xc8\x03\x01\x02\x03\x05\x01z"
    with pytest.raises(ValueError, match="allowed 0..255"):
        Extension(5, bytes(256))
    # §9: Length 0 is a length (no data bytes)
    assert decode(raw[:20] + b"\x05\x00").extensions == (Extension(5, b""),)


def test_over_long_bytes_are_rejected() -> None:
    raw = encode(Rreq(1, 2, 3, 4, 5))
    with pytest.raises(TrailingBytes, match="not a complete extension header"):
        decode(raw + b"\x07")
    with pytest.raises(TrailingBytes, match="type 0"):
        decode(raw + b"\x00\x00")
    with pytest.raises(TruncatedMessage, match="declares 9 data bytes"):
        decode(raw + b"\x07\x09abc")


def test_truncated_and_unknown_and_inconsistent_input_is_rejected_with_reason() -> None:
    with pytest.raises(TruncatedMessage, match="RREQ needs 24 bytes, got 23"):
        decode(encode(Rreq(1, 2, 3, 4, 5))[:23])
    with pytest.raises(TruncatedMessage, match="empty"):
        decode(b"")
    with pytest.raises(UnknownMessageType, match="type 9"):
        decode(b"\x09\x00")
    with pytest.raises(InvalidField, match="DestCount 0"):
        decode(b"\x03\x00\x00\x00")
    with pytest.raises(TruncatedMessage, match="DestCount 2"):
        decode(encode(Rerr(((1, 1), (2, 2))))[:-1])
    foreign = struct.pack(">BBBBIIII", 2, 0, 0, 0, 0xC0A80001, 1, 0x0A000001, 1)
    with pytest.raises(InvalidField, match="192.168.0.1 is not a node address"):
        decode(foreign)
    bcast = struct.pack(">BBBBIIII", 2, 0, 0, 0, 0x0A000001, 1, 0xFFFFFFFF, 1)
    with pytest.raises(InvalidField, match="originator address is 255.255.255.255"):
        decode(bcast)
    with pytest.raises(ValueError, match="broadcast address cannot appear"):
        encode(Rerr(((BROADCAST, 1),)))
    assert issubclass(MessageError, ValueError)


def test_address_mapping_avoids_subnet_and_broadcast_and_inverts() -> None:
    assert node_to_ipv4(0) == "10.0.0.1"
    assert node_to_ipv4(254) == "10.0.0.255"
    assert node_to_ipv4(MAX_NODE_INDEX) == "10.0.255.254"
    assert node_to_ipv4(BROADCAST) == "255.255.255.255"
    for i in (0, 1, 255, 256, 1000, MAX_NODE_INDEX):
        assert ipv4_to_node(node_to_ipv4(i)) == i
    with pytest.raises(ValueError):
        node_to_ipv4(MAX_NODE_INDEX + 1)
    with pytest.raises(InvalidField):
        ipv4_to_node("10.0.0.0")


def test_hello_is_an_rrep_about_the_sender() -> None:
    hello = make_hello(3, seq=8, lifetime_ms=2000)
    assert decode(encode(hello)) == hello
    assert is_hello(hello, sender=3)
    assert not is_hello(hello, sender=4)
    # a one-hop RREP from the destination has a different originator: not a Hello
    assert not is_hello(Rrep(dest=3, dest_seq=8, orig=0, lifetime_ms=6000), sender=3)


def test_encode_rejects_out_of_range_fields_naming_the_message() -> None:
    with pytest.raises(ValueError, match="cannot encode Rreq"):
        encode(Rreq(rreq_id=2**32, dest=1, dest_seq=0, orig=0, orig_seq=0))
    with pytest.raises(ValueError, match="hop count|out of range"):
        encode(Rrep(dest=1, dest_seq=0, orig=0, lifetime_ms=0, hop_count=256))
    with pytest.raises(ValueError, match="prefix size"):
        encode(Rrep(dest=1, dest_seq=0, orig=0, lifetime_ms=0, prefix_size=32))
    with pytest.raises(ValueError, match="no address"):
        encode(Rreq(rreq_id=1, dest=MAX_NODE_INDEX + 1, dest_seq=0, orig=0, orig_seq=0))


@settings(max_examples=100, deadline=None)
@given(rreqs)
def test_peek_rreq_key_agrees_with_decode(msg) -> None:
    raw = encode(msg)
    key = peek_rreq_key(raw)
    if msg.extensions:
        assert key is None  # only plain 24-byte RREQs take the shortcut
    else:
        assert key == (msg.orig, msg.rreq_id)
    assert peek_rreq_key(encode(Rrep(1, 2, 3, 4))) is None
