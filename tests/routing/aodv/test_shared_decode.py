"""``decode_shared``: one decoded message for all receivers of the same payload object,
and exactly what :func:`decode` returns."""

import struct

import pytest

from ugvnet.routing.aodv.messages import (
    UNSPECIFIED,
    Extension,
    MessageError,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    SharedDecoder,
    decode,
    decode_shared,
    encode,
    hear,
    hear_shared,
    is_hello,
    make_hello,
    peek_rreq_key,
)


def _rreq_bytes(rreq_id: int) -> bytes:
    # RFC 3561 §5.1 layout written out independently of encode(): type 1, flags, reserved,
    # hop count, RREQ ID, destination IP, dest seq, originator IP, orig seq (10.0.0.x)
    return struct.pack(">BBBBIIIII", 1, 0, 0, 2, rreq_id, 0x0A000004, 7, 0x0A000002, 9)


def test_receivers_of_one_payload_share_one_object_equal_to_a_fresh_decode() -> None:
    payload = _rreq_bytes(42)
    first = decode_shared(payload)
    assert decode_shared(payload) is first
    assert first == decode(payload)
    assert isinstance(first, Rreq) and first.rreq_id == 42 and first.hop_count == 2


def test_a_new_payload_object_is_decoded_again() -> None:
    a = _rreq_bytes(1)
    b = _rreq_bytes(2)
    ra, rb = decode_shared(a), decode_shared(b)
    assert (ra.rreq_id, rb.rreq_id) == (1, 2)
    # equal bytes in a different object: a fresh, equal decode (identity is the key)
    twin = bytes(bytearray(b))
    assert twin is not b and decode_shared(twin) == rb


def test_failures_raise_for_every_receiver() -> None:
    bad = b"\x01\x00\x00"  # an RREQ cut short
    for _ in range(2):
        with pytest.raises(MessageError):
            decode_shared(bad)


def test_mutable_buffers_are_not_remembered() -> None:
    calls = []

    def counting(data):
        calls.append(bytes(data))
        return decode(bytes(data))

    shared = SharedDecoder(counting)
    buf = bytearray(encode(make_hello(3, 5, 2000)))
    shared(buf)
    buf[8:12] = struct.pack(">I", 6)  # the Hello's sequence number changes in place
    assert shared(buf).dest_seq == 6
    assert len(calls) == 2


@pytest.mark.parametrize(
    "payload",
    [
        _rreq_bytes(7),
        encode(Rreq(3, 4, 5, 6, 7, extensions=(Extension(200, b"x"),))),
        encode(Rreq(3, 4, 5, 6, 7, extensions=(Extension(100, bytes(8)),))),  # skippable
        encode(Rerr(((3, 4),))),
        encode(RrepAck()),
        _rreq_bytes(7)[:1] + bytes(23),  # an RREQ's type and length, addresses out of range
        encode(make_hello(3, 5, 2000)),
        encode(make_hello(3, 5, 2000, (Extension(130, b"ab"), Extension(5, b"c")))),
        encode(Rrep(dest=3, dest_seq=8, orig=UNSPECIFIED, lifetime_ms=2000)),  # INET's Hello
        encode(Rrep(dest=3, dest_seq=8, orig=4, lifetime_ms=2000)),  # one-hop RREP, no Hello
        encode(Rrep(dest=3, dest_seq=8, orig=3, lifetime_ms=2000, hop_count=1)),
        b"\x01\x00\x00",  # truncated
    ],
)
def test_hear_agrees_with_decode_is_hello_and_peek(payload) -> None:
    heard = hear(payload)
    try:
        msg = decode(payload)
    except MessageError:
        msg = None
    assert heard.message == msg
    assert heard.rreq_key == peek_rreq_key(payload)
    for sender in range(8):  # is_hello(msg, sender) holds for exactly one sender, or none
        assert (heard.hello_of == sender) == (msg is not None and is_hello(msg, sender))
    types = {e.type for e in msg.extensions} if msg is not None else set()
    assert heard.unskippable == {t for t in types if t >= 128}


def test_hear_shared_is_one_object_per_payload() -> None:
    payload = encode(make_hello(9, 1, 2000))
    assert hear_shared(payload) is hear_shared(payload)
    assert hear_shared(payload).hello_of == 9
