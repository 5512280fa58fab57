"""Optional ARP (RFC 826) between the node drivers and any MAC (``link.arp.enabled``).

A unicast to a next hop whose hardware address the sender does not have waits while the
sender broadcasts an ARP request; the target answers with a unicast ARP reply, both sides
cache each other, and the waiting frames go. Parameters (:class:`ArpConfig`) follow ns-3's
``ArpCache`` defaults: entries live ``alive_timeout_s`` = 120 s, a request is repeated
after ``wait_reply_timeout_s`` = 1 s up to ``max_retries`` = 3 times, and at most
``pending_frames`` = 3 frames wait per unresolved address (more are dropped). When a
request is given up, every waiting frame goes back to its router as
:class:`~ugvnet.routing.base.LinkFailure` (the link layer could not deliver it).

ARP frames are 28-byte ARP packets (in the 802.11 MPDU after LLC/SNAP, as IP datagrams
are); the pcap shows them as Ethernet ARP. They never reach the routers.

:class:`ArpLayer` is itself a :class:`~ugvnet.netsim.frame.LinkLayer` around the MAC and
a :class:`~ugvnet.netsim.frame.FrameSink` list for it: per node it keeps the one frame the
MAC holds, its own FIFO of frames for the MAC (requests, replies, released frames) that go
before the node's next frame, and tells the node its frame is done when the MAC finished
it (or, for a frame left waiting for a reply, when its request is done).
"""

from __future__ import annotations

import struct
from collections import deque
from collections.abc import Sequence

from ugvnet.netsim.frame import ARP, Frame, FrameSink, LinkLayer
from ugvnet.netsim.kernel import Kernel
from ugvnet.routing.aodv.messages import node_to_ipv4_int
from ugvnet.routing.base import BROADCAST, Router

#: ARP packet for IPv4 over Ethernet-style 6-byte addresses (RFC 826): 28 bytes.
ARP_BYTES = 28
OP_REQUEST, OP_REPLY = 1, 2
_ARP = struct.Struct(">HHBBH6sI6sI")


def node_hw(node: int) -> bytes:
    """The 6-byte hardware address of ``node`` (as in the pcap: 02:00 + IPv4)."""
    return b"\x02\x00" + struct.pack(">I", node_to_ipv4_int(node))


def arp_packet(op: int, sender: int, target: int) -> bytes:
    """An RFC 826 ARP packet (htype 1, ptype IPv4) from ``sender`` about ``target``."""
    target_hw = bytes(6) if op == OP_REQUEST else node_hw(target)
    return _ARP.pack(
        1,
        0x0800,
        6,
        4,
        op,
        node_hw(sender),
        node_to_ipv4_int(sender),
        target_hw,
        node_to_ipv4_int(target),
    )


class _Sink:
    """What the MAC sees of one node when ARP sits between them."""

    __slots__ = ("arp", "node", "router")

    def __init__(self, arp: ArpLayer, node: FrameSink) -> None:
        self.arp = arp
        self.node = node
        self.router: Router = node.router

    def receive(self, frame: Frame, now: float, t_tx: float) -> None:
        if frame.kind == ARP:
            self.arp.on_arp(self.address, frame, now)
        else:
            self.node.receive(frame, now, t_tx)

    @property
    def address(self) -> int:
        return self.node.address

    def transmit_done(self, now: float) -> None:
        self.arp.on_mac_done(self.node.address, now)

    def link_failed(self, frame: Frame, now: float) -> None:
        if frame.kind != ARP:
            self.node.link_failed(frame, now)

    def frame_expired(self, frame: Frame, now: float) -> None:
        if frame.kind != ARP:
            self.node.frame_expired(frame, now)

    def dispatch(self, actions: list, now: float) -> None:
        self.node.dispatch(actions, now)


class ArpLayer:
    """ARP for every node around one MAC (module docstring)."""

    def __init__(self, mac: LinkLayer, kernel: Kernel, config, metrics) -> None:
        self.mac = mac
        self.kernel = kernel
        self.metrics = metrics
        self.alive_s = config.alive_timeout_s
        self.wait_s = config.wait_reply_timeout_s
        self.max_retries = config.max_retries
        self.pending_max = config.pending_frames
        self.nodes: Sequence[FrameSink] = []
        self.counters = {
            "arp_requests": 0,
            "arp_replies": 0,
            "arp_pending_drops": 0,
            "arp_failures": 0,
        }

    def attach(self, nodes: Sequence[FrameSink]) -> None:
        """Connect the node drivers; the MAC gets ARP's sinks in front of them."""
        n = len(nodes)
        self.nodes = nodes
        # per node: cache (address -> expiry s), waiting frames and request state per
        # unresolved address, own FIFO for the MAC, whether the MAC holds a frame of this
        # node and whether that frame is the node's own
        self.cache: list[dict[int, float]] = [{} for _ in range(n)]
        self.pending: list[dict[int, list[Frame]]] = [{} for _ in range(n)]
        self.tries: list[dict[int, int]] = [{} for _ in range(n)]
        self.out: list[deque[tuple[Frame, bool]]] = [deque() for _ in range(n)]
        self.in_mac = [False] * n
        self.owned = [False] * n
        self.mac.attach([_Sink(self, node) for node in nodes])

    def stats(self) -> dict[str, int]:
        """The MAC's counters plus ARP requests and replies sent, frames dropped from full
        waiting queues, and addresses given up."""
        return self.mac.stats() | self.counters

    # ------------------------------------------------------------------ from the node
    def transmit(self, frame: Frame, t: float) -> None:
        """The node's next frame (one at a time, as for any MAC)."""
        i = frame.sender
        hop = frame.next_hop
        now = self.kernel.now
        if hop == BROADCAST or self.cache[i].get(hop, -1.0) >= now:
            self._to_mac(i, frame, True, now)
            return
        waiting = self.pending[i].get(hop)
        if waiting is not None:  # a request is on its way: wait with the others
            if len(waiting) < self.pending_max:
                waiting.append(frame)
            else:
                self.counters["arp_pending_drops"] += 1
                self.nodes[i].link_failed(frame, now)
            self.nodes[i].transmit_done(now)
            return
        self.pending[i][hop] = [frame]
        self.tries[i][hop] = 0
        # the request takes the place of the node's frame in the MAC
        self._to_mac(i, self._request(i, hop, now), True, now)

    def _request(self, i: int, hop: int, now: float) -> Frame:
        self.counters["arp_requests"] += 1
        self.kernel.schedule(now + self.wait_s, self._reply_timeout, (i, hop, self.tries[i][hop]))
        return Frame(ARP, i, BROADCAST, 0, ARP_BYTES, arp_packet(OP_REQUEST, i, hop))

    def _reply_timeout(self, args: tuple[int, int, int]) -> None:
        i, hop, attempt = args
        if hop not in self.pending[i] or self.tries[i][hop] != attempt:
            return  # resolved, or a later request is running
        now = self.kernel.now
        if attempt + 1 > self.max_retries:
            self.counters["arp_failures"] += 1
            frames = self.pending[i].pop(hop)
            del self.tries[i][hop]
            for frame in frames:
                self.nodes[i].link_failed(frame, now)
            return
        self.tries[i][hop] = attempt + 1
        self._to_mac(i, self._request(i, hop, now), False, now)

    # ------------------------------------------------------------------ from the MAC
    def on_arp(self, i: int, frame: Frame, now: float) -> None:
        """Node ``i`` received an ARP packet."""
        assert frame.payload is not None  # an ARP frame carries its packet (_request/_reply)
        fields = _ARP.unpack(frame.payload)
        op, tpa = fields[4], fields[8]
        if tpa != node_to_ipv4_int(i):
            return
        spa = frame.sender  # the sender's protocol address, as a node index
        self._learn(i, spa, now)
        if op == OP_REQUEST:
            self.counters["arp_replies"] += 1
            reply = Frame(ARP, i, spa, 0, ARP_BYTES, arp_packet(OP_REPLY, i, spa))
            self._to_mac(i, reply, False, now)

    def _learn(self, i: int, other: int, now: float) -> None:
        self.cache[i][other] = now + self.alive_s
        frames = self.pending[i].pop(other, None)
        if frames:
            del self.tries[i][other]
            for frame in frames:
                self._to_mac(i, frame, False, now)

    def on_mac_done(self, i: int, now: float) -> None:
        """The MAC finished node ``i``'s frame: next from ARP's FIFO, else tell the node."""
        self.in_mac[i] = False
        owned = self.owned[i]
        self.owned[i] = False
        if self.out[i]:
            frame, own = self.out[i].popleft()
            self._start(i, frame, own, now)
        if owned:  # its next frame queues behind ARP's if the MAC is busy again
            self.nodes[i].transmit_done(now)

    def _to_mac(self, i: int, frame: Frame, own: bool, now: float) -> None:
        if self.in_mac[i]:
            self.out[i].append((frame, own))
        else:
            self._start(i, frame, own, now)

    def _start(self, i: int, frame: Frame, own: bool, now: float) -> None:
        self.in_mac[i] = True
        self.owned[i] = own
        self.mac.transmit(frame, now)
