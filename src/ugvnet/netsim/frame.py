"""Frames, airtime, and what the link layer and the node driver need of each other.

This is a leaf module: the MACs (:mod:`ugvnet.netsim.mac`), the PHYs
(:mod:`ugvnet.netsim.phy`), the node driver and the pcap writer all import it, and it
imports none of them. The small :class:`typing.Protocol` classes below are the only
contract between those layers:

- :class:`LinkLayer` is what a node driver needs of its MAC: ``transmit(frame, t)`` for
  one frame at a time (the driver owns the transmit queue and hands over the next frame on
  ``transmit_done``).
- :class:`FrameSink` is what a MAC needs of a node driver: deliver a received frame, say a
  frame is done, report a link failure, run router actions.
- :class:`FrameRecorder` is what a MAC needs of a capture (the pcap writer).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from ugvnet.routing.base import DataPacket, Event, Router

#: IPv4 (20 bytes, no options) + UDP (8 bytes) headers around every payload.
IP_UDP_HEADER_BYTES = 28

CONTROL = 0
DATA = 1
#: An ARP packet (:mod:`ugvnet.netsim.arp`): never handed to a router.
ARP = 2


@dataclass(slots=True, eq=False)
class Frame:
    """One IP datagram handed to the link layer by a node.

    ``payload`` is the routing message (control frames); ``packet`` the application datagram
    (data frames). ``ip_bytes`` is the IP datagram length (payload + 28). ``attempts``
    counts the transmissions of this frame after the first (MAC retries). ``queued_s`` is
    when the node driver put it on its transmit queue (None for frames that did not come
    through one, such as ARP's own); the ``dcf`` MAC's queue lifetime counts from it.
    """

    kind: int
    sender: int
    next_hop: int
    ttl: int
    ip_bytes: int
    payload: bytes | None = None
    packet: DataPacket | None = None
    attempts: int = 0
    queued_s: float | None = None


def dsss_airtime_s(psdu_bytes: int, rate_bps: float, plcp_s: float = 192e-6) -> float:
    """Seconds an 802.11b (DSSS/CCK) PPDU occupies the air: the PLCP preamble and header
    (``plcp_s``; 192 us for the long preamble, IEEE 802.11-2016 §16.2.2) followed by
    ``psdu_bytes`` at ``rate_bps``."""
    return plcp_s + 8.0 * psdu_bytes / rate_bps


class FrameSink(Protocol):
    """The node-driver side of the link layer (one per node, index = address)."""

    router: Router

    @property
    def address(self) -> int:
        """The node's address (its index)."""

    def receive(self, frame: Frame, now: float, t_tx: float) -> None:
        """``frame`` arrived intact at ``now``; its transmission started at ``t_tx``."""

    def transmit_done(self, now: float) -> None:
        """The MAC is ready for the node's next frame at ``now``."""

    def link_failed(self, frame: Frame, now: float) -> None:
        """A unicast ``frame`` could not be delivered (retries exhausted)."""

    def frame_expired(self, frame: Frame, now: float) -> None:
        """The MAC discarded ``frame`` unsent: it outstayed the queue lifetime."""

    def dispatch(self, actions: list, now: float) -> None:
        """Carry out router ``actions`` at ``now``."""


class LinkLayer(Protocol):
    """A MAC as the node drivers see it."""

    def attach(self, nodes: Sequence[FrameSink]) -> None:
        """Connect the node drivers (index = node address)."""

    def transmit(self, frame: Frame, t: float) -> None:
        """Send ``frame`` (one at a time per node) from time ``t`` (>= now)."""

    def stats(self) -> dict[str, int]:
        """MAC-specific counters for the run's ``metrics["link"]`` (empty if none)."""


class FrameRecorder(Protocol):
    """A capture of the IP datagrams put on the air (:class:`~ugvnet.netsim.pcap.PcapWriter`)."""

    def record(self, t_s: float, frame: Frame) -> None:
        """``frame`` was first put on the air at ``t_s``."""


#: Signature of a router's ``handle`` as the link layer calls it for broadcasts.
Handler = Callable[[float, Event], Any]
