"""Bytes on the emulated (or real) wire: the data-plane encapsulation and IPv4 helpers.

Control messages need no encoding here: the router's RFC 3561 bytes go into a UDP/654
datagram unchanged. Data packets travel hop by hop inside a UDP datagram to port
:data:`ENCAP_PORT` of the next hop, because fields of the simulator's
:class:`~ugvnet.routing.base.DataPacket` that are not in an IPv4 header must travel with
the packet (LocPred's loop guard ``visited`` and its local-hop count). Layout, big-endian::

    0  magic 0x55 0x47 ("UG")   2  version (1)   3  local hops (``local_hops``)
    4  n = number of visited nodes (0-255)       5  n x u16 node indices, source first
    5 + 2n  the application's IPv4 packet, its TTL as the router last set it

``hops`` is ``len(visited) - 1`` (the sender is the last visited node). The application's
payload is not touched; the inner IPv4 TTL is the packet's ``ttl`` (rewritten with a fresh
header checksum at each hop), so the destination application sees ``sent TTL - (hops - 1)``.

The CBR payload of the emulator is the simulator's: ``(flow u32, seq u32, uid u64)``
big-endian, then zeros (``netsim/pcap.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from ugvnet.routing.aodv.messages import MAX_NODE_INDEX

#: UDP port of the hop-by-hop data encapsulation (next to AODV's 654, unassigned by IANA).
ENCAP_PORT = 6540
ENCAP_MAGIC = b"UG"
ENCAP_VERSION = 1
_HEAD = struct.Struct(">2sBBB")
CBR_HEAD = struct.Struct(">IIQ")
IPV4_MIN_HEADER = 20


class WireError(ValueError):
    """A datagram that is not a well-formed encapsulated packet."""


def encode_data(visited: Sequence[int], local_hops: int, ip_packet: bytes) -> bytes:
    """The encapsulation of ``ip_packet`` with its routing fields (see module docstring)."""
    if len(visited) > 255:
        raise WireError(f"{len(visited)} visited nodes (at most 255 fit)")
    if not 0 <= local_hops <= 255:
        raise WireError(f"local hop count {local_hops} outside 0..255")
    head = _HEAD.pack(ENCAP_MAGIC, ENCAP_VERSION, local_hops, len(visited))
    return head + struct.pack(f">{len(visited)}H", *visited) + ip_packet


def decode_data(datagram: bytes) -> tuple[list[int], int, bytes]:
    """``(visited, local_hops, ip_packet)`` from an encapsulated datagram."""
    if len(datagram) < _HEAD.size:
        raise WireError(f"{len(datagram)} bytes, shorter than the {_HEAD.size}-byte header")
    magic, version, local_hops, count = _HEAD.unpack_from(datagram)
    if magic != ENCAP_MAGIC or version != ENCAP_VERSION:
        raise WireError(f"magic {magic!r} version {version}, expected {ENCAP_MAGIC!r} 1")
    end = _HEAD.size + 2 * count
    if len(datagram) < end + IPV4_MIN_HEADER:
        raise WireError(f"{len(datagram)} bytes, too short for {count} nodes and IPv4")
    visited = list(struct.unpack_from(f">{count}H", datagram, _HEAD.size))
    if any(v > MAX_NODE_INDEX for v in visited):
        raise WireError(f"visited node index above {MAX_NODE_INDEX}")
    return visited, local_hops, datagram[end:]


def ipv4_checksum(header: bytes) -> int:
    """RFC 791 header checksum (ones' complement of the ones' complement sum of 16-bit
    words, computed over ``header`` with its checksum field zero)."""
    total = sum(struct.unpack(f">{len(header) // 2}H", header))
    while total >> 16:
        total = (total & 0xFFFF) + (total >> 16)
    return ~total & 0xFFFF


def ipv4_fields(packet: bytes) -> tuple[int, int, int] | None:
    """``(source, destination, ttl)`` of an IPv4 packet (addresses as 32-bit integers), or
    None if ``packet`` is not IPv4 (e.g. an IPv6 packet read from the TUN)."""
    if len(packet) < IPV4_MIN_HEADER or packet[0] >> 4 != 4:
        return None
    src, dst = struct.unpack_from(">II", packet, 12)
    return src, dst, packet[8]


def with_ttl(packet: bytes, ttl: int) -> bytes:
    """``packet`` (IPv4) with its TTL set to ``ttl`` and the header checksum recomputed."""
    if packet[8] == ttl:
        return packet
    ihl = (packet[0] & 0x0F) * 4
    header = bytearray(packet[:ihl])
    header[8] = ttl & 0xFF
    header[10:12] = b"\x00\x00"
    header[10:12] = struct.pack(">H", ipv4_checksum(bytes(header)))
    return bytes(header) + packet[ihl:]


def cbr_payload(flow: int, seq: int, uid: int, size_bytes: int) -> bytes:
    """The simulator's CBR payload of ``size_bytes``: (flow, seq, uid), then zeros."""
    head = CBR_HEAD.pack(flow & 0xFFFFFFFF, seq & 0xFFFFFFFF, uid)
    return head[:size_bytes] if size_bytes <= CBR_HEAD.size else head + bytes(size_bytes - 16)


def cbr_header(payload: bytes) -> tuple[int, int, int] | None:
    """``(flow, seq, uid)`` of a CBR payload, or None if it is too short."""
    if len(payload) < CBR_HEAD.size:
        return None
    return CBR_HEAD.unpack_from(payload)


def cbr_uid_of(packet: bytes, port: int) -> int | None:
    """The CBR uid inside an IPv4/UDP ``packet`` to ``port``, or None if it is not one."""
    if len(packet) < IPV4_MIN_HEADER or packet[0] >> 4 != 4 or packet[9] != 17:
        return None
    ihl = (packet[0] & 0x0F) * 4
    if len(packet) < ihl + 8 or struct.unpack_from(">H", packet, ihl + 2)[0] != port:
        return None
    head = cbr_header(packet[ihl + 8 :])
    return None if head is None else head[2]
