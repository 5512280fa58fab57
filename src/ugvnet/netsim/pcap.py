"""Classic libpcap capture of every frame the simulator puts on the air.

File format: the classic pcap header (magic ``0xa1b2c3d4``, version 2.4, microsecond
timestamps, snaplen 65535) with link type ``LINKTYPE_ETHERNET`` (1). Each record is an
Ethernet II header, so the capture shows the hop (source MAC = transmitting node,
destination MAC = next hop or ff:ff:ff:ff:ff:ff; a node's MAC is ``02:00`` followed by its
IPv4 address), then one IPv4 datagram: IPv4 (20 bytes, no options, correct header checksum,
identification counting per sender) + UDP (8 bytes, checksum 0 = none, allowed for IPv4 by
RFC 768). Routing messages use source and destination port 654 and carry the router's bytes
unchanged; ARP packets (optional ARP) are Ethernet ARP records (EtherType 0x0806); CBR data
uses the configured port and a payload of the packet's size whose first
16 bytes are (flow, seq, uid) big-endian, the rest zeros. Timestamps are the simulated
transmission start. Each IP datagram appears once per hop (MAC retries are below IP).

IP addresses are end to end (a forwarded data packet keeps its source's address). Node ``i``
has the address from :func:`ugvnet.routing.aodv.messages.node_to_ipv4_int` (10.0.0.1 for
node 0); broadcasts go to 255.255.255.255. Output depends only on the run, so the same seed
gives a byte-identical file.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import BinaryIO

from ugvnet.errors import InputError
from ugvnet.netsim.frame import ARP, CONTROL, Frame
from ugvnet.routing.aodv.messages import node_to_ipv4_int
from ugvnet.routing.base import AODV_PORT, BROADCAST

LINKTYPE_ETHERNET = 1
_GLOBAL_HEADER = struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, LINKTYPE_ETHERNET)
_ETHERTYPE_IPV4 = b"\x08\x00"
_ETHERTYPE_ARP = b"\x08\x06"
_BROADCAST_MAC = b"\xff" * 6
_RECORD = struct.Struct("<IIII")
_IP = struct.Struct(">BBHHHBBHII")
_UDP = struct.Struct(">HHHH")
_DATA_HEAD = struct.Struct(">IIQ")
IPPROTO_UDP = 17
#: Source port of CBR data (an ephemeral port).
DATA_SOURCE_PORT = 49153


def ipv4_checksum(header: bytes) -> int:
    """RFC 791 header checksum: ones' complement of the ones' complement sum of 16-bit words
    (computed with the checksum field zero)."""
    total = sum(struct.unpack(f">{len(header) // 2}H", header))
    while total >> 16:
        total = (total & 0xFFFF) + (total >> 16)
    return ~total & 0xFFFF


def ipv4_udp_datagram(
    src_ip: int, dst_ip: int, ttl: int, ident: int, sport: int, dport: int, payload: bytes
) -> bytes:
    """An IPv4 + UDP datagram (bytes) carrying ``payload``."""
    total = 28 + len(payload)
    head = _IP.pack(0x45, 0, total, ident & 0xFFFF, 0, ttl & 0xFF, IPPROTO_UDP, 0, src_ip, dst_ip)
    head = head[:10] + struct.pack(">H", ipv4_checksum(head)) + head[12:]
    return head + _UDP.pack(sport, dport, 8 + len(payload), 0) + payload


def node_mac(node: int) -> bytes:
    """The 6-byte MAC address of ``node`` (broadcast for BROADCAST)."""
    if node == BROADCAST:
        return _BROADCAST_MAC
    return b"\x02\x00" + struct.pack(">I", node_to_ipv4_int(node))


def data_payload(flow: int, seq: int, uid: int, size_bytes: int) -> bytes:
    """Deterministic CBR payload of ``size_bytes``: (flow, seq, uid) then zeros."""
    head = _DATA_HEAD.pack(flow & 0xFFFFFFFF, seq & 0xFFFFFFFF, uid)
    if size_bytes <= len(head):
        return head[:size_bytes]
    return head + bytes(size_bytes - len(head))


class PcapWriter:
    """Collects transmitted frames and writes them to a pcap file in time order on close."""

    def __init__(self, path: str | Path, data_port: int = 9) -> None:
        self.path = Path(path)
        self.data_port = data_port
        try:
            self._fh: BinaryIO = self.path.open("wb")
        except OSError as exc:
            raise InputError("pcap", str(path), f"a writable file path ({exc})") from None
        self._fh.write(_GLOBAL_HEADER)
        self._ident: dict[int, int] = {}
        self._pending: list[tuple[float, int, bytes]] = []
        self.records = 0

    def record(self, t_s: float, frame: Frame) -> None:
        """Append the IP datagram of ``frame``, sent at simulated time ``t_s``."""
        sender = frame.sender
        if frame.kind == ARP:  # Ethernet ARP (RFC 826): the packet as sent, no IP header
            assert frame.payload is not None
            record = node_mac(frame.next_hop) + node_mac(sender) + _ETHERTYPE_ARP + frame.payload
            self._pending.append((t_s, self.records, record))
            self.records += 1
            return
        ident = self._ident.get(sender, 0)
        self._ident[sender] = ident + 1
        if frame.kind == CONTROL:
            sport = dport = AODV_PORT
            payload = frame.payload
            assert payload is not None  # a control frame carries its message
            src_ip = node_to_ipv4_int(sender)
            dst_ip = node_to_ipv4_int(frame.next_hop)
        else:
            packet = frame.packet
            assert packet is not None  # a data frame carries its datagram
            sport, dport = DATA_SOURCE_PORT, self.data_port
            payload = data_payload(packet.flow, packet.seq, packet.uid, packet.size_bytes)
            src_ip = node_to_ipv4_int(packet.src)
            dst_ip = node_to_ipv4_int(packet.dst)
        datagram = (
            node_mac(frame.next_hop)
            + node_mac(sender)
            + _ETHERTYPE_IPV4
            + ipv4_udp_datagram(src_ip, dst_ip, frame.ttl, ident, sport, dport, payload)
        )
        self._pending.append((t_s, self.records, datagram))
        self.records += 1

    def close(self) -> None:
        """Write the records in time order (ties in transmission order) and close the file.

        Records are held until here because a link layer may start a frame (a retry, a
        frame queued behind an ACK) slightly later than a frame started by a later event.
        """
        self._pending.sort(key=lambda rec: (rec[0], rec[1]))
        write = self._fh.write
        for t_s, _, datagram in self._pending:
            sec, usec = divmod(round(t_s * 1e6), 1_000_000)
            write(_RECORD.pack(sec, usec, len(datagram), len(datagram)))
            write(datagram)
        self._pending.clear()
        self._fh.close()
