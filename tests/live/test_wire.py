"""The data-plane encapsulation and IPv4 helpers (no privileges needed)."""

from __future__ import annotations

import struct

import pytest

from ugvnet.live.wire import (
    WireError,
    cbr_header,
    cbr_payload,
    cbr_uid_of,
    decode_data,
    encode_data,
    ipv4_checksum,
    ipv4_fields,
    with_ttl,
)
from ugvnet.netsim.pcap import data_payload, ipv4_udp_datagram

# The standard worked example of the IPv4 header checksum (Wikipedia, "Internet checksum"):
# 192.168.0.1 -> 192.168.0.199, TTL 64, UDP, total length 115, checksum 0xb861.
KNOWN_HEADER = bytes.fromhex("450000730000400040110000c0a80001c0a800c7")


def _sum16(data: bytes) -> int:
    total = sum(struct.unpack(f">{len(data) // 2}H", data))
    while total >> 16:
        total = (total & 0xFFFF) + (total >> 16)
    return total


def test_checksum_matches_the_known_header():
    assert ipv4_checksum(KNOWN_HEADER) == 0xB861


def test_with_ttl_rewrites_ttl_and_keeps_a_valid_checksum():
    packet = ipv4_udp_datagram(0x0A000001, 0x0A000005, 64, 7, 49153, 9, b"x" * 20)
    out = with_ttl(packet, 61)
    assert out[8] == 61 and out[20:] == packet[20:]
    assert _sum16(out[:20]) == 0xFFFF  # a correct header sums to all ones
    assert ipv4_fields(out) == (0x0A000001, 0x0A000005, 61)


def test_encapsulation_round_trip_keeps_routing_fields_and_packet():
    packet = ipv4_udp_datagram(0x0A000001, 0x0A000005, 60, 1, 1000, 9, b"payload")
    datagram = encode_data([0, 3, 65532], 2, packet)
    assert datagram[:3] == b"UG\x01" and datagram[3] == 2 and datagram[4] == 3
    assert decode_data(datagram) == ([0, 3, 65532], 2, packet)


@pytest.mark.parametrize(
    "datagram",
    [b"UG", b"XX\x01\x00\x00" + bytes(20), b"UG\x02\x00\x00" + bytes(20), b"UG\x01\x00\x05"],
)
def test_decode_rejects_malformed_datagrams(datagram):
    with pytest.raises(WireError):
        decode_data(datagram)


def test_encode_rejects_what_does_not_fit():
    with pytest.raises(WireError):
        encode_data(list(range(256)), 0, bytes(20))
    with pytest.raises(WireError):
        encode_data([], 256, bytes(20))


def test_cbr_payload_is_the_simulators_and_found_by_port():
    for size in (8, 16, 512):
        assert cbr_payload(3, 17, 123456789, size) == data_payload(3, 17, 123456789, size)
    payload = cbr_payload(3, 17, 99, 64)
    assert cbr_header(payload) == (3, 17, 99)
    packet = ipv4_udp_datagram(0x0A000001, 0x0A000002, 64, 0, 49153, 9, payload)
    assert cbr_uid_of(packet, 9) == 99
    assert cbr_uid_of(packet, 10) is None
    assert ipv4_fields(b"\x60" + bytes(39)) is None  # IPv6 is not ours
