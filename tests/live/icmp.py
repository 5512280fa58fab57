"""ICMP echo ("ping") from inside a namespace with a raw socket, reading the reply's TTL
(the image has no ping binary; the echo replies come from the destination's kernel)."""

from __future__ import annotations

import os
import select
import socket
import struct
import time


def _checksum(data: bytes) -> int:
    if len(data) % 2:
        data += b"\x00"
    total = sum(struct.unpack(f"!{len(data) // 2}H", data))
    while total >> 16:
        total = (total & 0xFFFF) + (total >> 16)
    return ~total & 0xFFFF


def ping(namespace: str, dst: str, count: int, interval_s: float, timeout_s: float):
    """Send ``count`` echo requests; return ``[(seq, reply TTL, rtt s)]`` of the replies."""
    from ugvnet.live.dataplane import in_netns

    with in_netns(namespace):  # per thread: the emulator's thread may be in another one
        sock = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_ICMP)
    ident = os.getpid() & 0xFFFF
    sent: dict[int, float] = {}
    replies = []
    deadline = time.monotonic() + timeout_s
    next_send = time.monotonic()
    seq = 0
    with sock:
        while time.monotonic() < deadline and len(replies) < count:
            now = time.monotonic()
            if seq < count and now >= next_send:
                head = struct.pack("!BBHHH", 8, 0, 0, ident, seq)
                body = b"ugvnet-ping" + bytes(21)
                msg = struct.pack("!BBHHH", 8, 0, _checksum(head + body), ident, seq) + body
                sock.sendto(msg, (dst, 0))
                sent[seq] = now
                seq += 1
                next_send = now + interval_s
            ready, _, _ = select.select([sock], [], [], 0.05)
            if not ready:
                continue
            packet, (src, _) = sock.recvfrom(2048)
            ihl = (packet[0] & 0x0F) * 4
            kind, _, _, rid, rseq = struct.unpack_from("!BBHHH", packet, ihl)
            if kind == 0 and rid == ident and src == dst and rseq in sent:
                replies.append((rseq, packet[8], time.monotonic() - sent.pop(rseq)))
    return replies
