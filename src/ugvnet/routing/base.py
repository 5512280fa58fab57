"""Events in, actions out: the contract between a sans-IO router and its driver.

A router never reads a clock, touches a socket or draws a random number it was not given.
The driver (the network simulator, or a real UDP socket loop) feeds it events with the
current time and carries out the actions it returns, in order.

Addresses are node indices (``int``); :data:`BROADCAST` is the limited-broadcast address.
Control messages travel as encoded bytes (RFC 3561 wire format) so that the driver can put
them on a wire or in a pcap unchanged.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from enum import StrEnum

from ugvnet.routing._frozen import slot_init

BROADCAST = -1
AODV_PORT = 654


class DropReason(StrEnum):
    """Why a data packet was discarded (counted per reason in the run metrics)."""

    NO_ROUTE = "no_route"  # discovery gave up (RREQ_RETRIES exhausted)
    BUFFER_TIMEOUT = "buffer_timeout"  # waited too long in the discovery buffer
    BUFFER_OVERFLOW = "buffer_overflow"  # discovery buffer full
    QUEUE_OVERFLOW = "queue_overflow"  # link-layer transmit queue full (driver)
    TTL_EXPIRED = "ttl"  # IP TTL reached zero
    LINK_BREAK = "link_break"  # next hop unreachable and no alternative
    CHANNEL_LOSS = "channel_loss"  # lost on the air (driver)
    LOOP = "loop"  # would revisit a node (local forwarding guard)


@slot_init
@dataclass(frozen=True, slots=True)
class DataPacket:
    """An application datagram (CBR over UDP) as routers see it: an immutable header.

    Nobody edits a header. A router that changes one of its fields makes a new header
    (:meth:`with_routing`) and returns it in its actions (``SendData``, ``Deliver``,
    ``Drop``); a header once handed to a driver never changes, so the copy in a frame, in a
    router's buffer and in a neighbour's reception cannot disagree. Each field has one
    owner:

    - the creator of the packet (the application, i.e. the simulator's traffic source or
      the live driver's TUN reader) sets ``uid``, ``src``, ``dst``, ``size_bytes``,
      ``created_s`` (s), ``flow``, ``seq``, the initial ``ttl`` and ``datagram``;
    - routers set ``ttl``, ``hops``, ``visited`` and ``local_hops``.

    What drivers measure about a packet (the source's first transmission, for the delay
    without route discovery) they keep in their own tables, keyed by ``uid``.

    ``visited`` lists the nodes that have held the packet, source first: a router appends
    itself when it takes the packet (from the application or from a neighbour), so the
    header a node sends ends with that node. ``hops`` counts the links it crossed
    (``len(visited) - 1`` once a router has taken it). Each forwarding node decrements
    ``ttl`` (the IP TTL). ``local_hops`` counts AODV-LocPred's local-forwarding decisions
    (§4.2.1); AODV carries it unchanged. ``datagram`` holds the application's bytes where a
    driver needs them back (the live driver's IPv4 packet); routers carry it unchanged and
    the simulator leaves it empty.
    """

    uid: int
    src: int
    dst: int
    size_bytes: int
    created_s: float
    flow: int = 0
    seq: int = 0
    ttl: int = 64
    hops: int = 0
    visited: tuple[int, ...] = ()
    local_hops: int = 0
    datagram: bytes = b""

    def with_routing(
        self, ttl: int, hops: int, visited: tuple[int, ...], local_hops: int
    ) -> DataPacket:
        """A copy with the router-owned fields replaced (the application's fields kept).

        Routers call this at every hop, so it fills the new header's slots directly: a
        frozen dataclass's ``__init__`` assigns each field through ``object.__setattr__``,
        and :func:`dataclasses.replace` costs several times more again; the slot
        descriptors do the same assignments in about two thirds of ``__init__``'s time.
        """
        new = _new_object(DataPacket)
        _set_uid(new, self.uid)
        _set_src(new, self.src)
        _set_dst(new, self.dst)
        _set_size_bytes(new, self.size_bytes)
        _set_created_s(new, self.created_s)
        _set_flow(new, self.flow)
        _set_seq(new, self.seq)
        _set_ttl(new, ttl)
        _set_hops(new, hops)
        _set_visited(new, visited)
        _set_local_hops(new, local_hops)
        _set_datagram(new, self.datagram)
        return new


_new_object = object.__new__
_set_uid = DataPacket.__dict__["uid"].__set__
_set_src = DataPacket.__dict__["src"].__set__
_set_dst = DataPacket.__dict__["dst"].__set__
_set_size_bytes = DataPacket.__dict__["size_bytes"].__set__
_set_created_s = DataPacket.__dict__["created_s"].__set__
_set_flow = DataPacket.__dict__["flow"].__set__
_set_seq = DataPacket.__dict__["seq"].__set__
_set_ttl = DataPacket.__dict__["ttl"].__set__
_set_hops = DataPacket.__dict__["hops"].__set__
_set_visited = DataPacket.__dict__["visited"].__set__
_set_local_hops = DataPacket.__dict__["local_hops"].__set__
_set_datagram = DataPacket.__dict__["datagram"].__set__


# ----------------------------------------------------------------------------- events
@slot_init
@dataclass(frozen=True, slots=True)
class ControlReceived:
    """A routing-protocol message arrived from neighbour ``sender`` with IP TTL ``ttl``.

    ``unicast`` says whether the frame was addressed to this node (True) or broadcast
    (False, the default). Drivers that cannot tell leave it False; so does a broadcast,
    whose one event the link layer shares among all its receivers.
    """

    payload: bytes
    sender: int
    ttl: int
    unicast: bool = False


@slot_init
@dataclass(frozen=True, slots=True)
class DataReceived:
    """A data packet arrived from neighbour ``sender`` (to deliver or forward)."""

    packet: DataPacket
    sender: int


@slot_init
@dataclass(frozen=True, slots=True)
class AppSend:
    """The local application hands a packet to the network layer."""

    packet: DataPacket


@slot_init
@dataclass(frozen=True, slots=True)
class TimerExpired:
    """A timer set earlier with :class:`SetTimer` fired."""

    key: Hashable


@slot_init
@dataclass(frozen=True, slots=True)
class LinkFailure:
    """Link-layer feedback: a unicast to ``next_hop`` could not be delivered.

    Exactly one of ``packet`` (a data packet) or ``payload`` (a control message) is set.
    ``packet`` is the header exactly as the router put it in the failed ``SendData``.
    """

    next_hop: int
    packet: DataPacket | None = None
    payload: bytes | None = None


@slot_init
@dataclass(frozen=True, slots=True)
class LocationEstimate:
    """The node's own position/velocity estimate from its on-board filter.

    ``state`` is the 6-state mean ``[x, vx, ax, y, vy, ay]`` (m, m/s, m/s^2), ``cov`` its
    (6, 6) covariance. Drivers that run localization deliver this every filter step;
    protocols that do not use positions ignore it.
    """

    state: tuple[float, ...]
    cov: tuple[tuple[float, ...], ...]


Event = ControlReceived | DataReceived | AppSend | TimerExpired | LinkFailure | LocationEstimate


# ----------------------------------------------------------------------------- actions
@slot_init
@dataclass(frozen=True, slots=True)
class SendControl:
    """Transmit a control message to ``next_hop`` (or :data:`BROADCAST`) with IP TTL ``ttl``.

    The driver adds broadcast jitter (RFC 5148) when ``jitter`` is true.
    """

    payload: bytes
    next_hop: int
    ttl: int = 1
    jitter: bool = True


@slot_init
@dataclass(frozen=True, slots=True)
class SendData:
    """Transmit a data packet to neighbour ``next_hop``."""

    packet: DataPacket
    next_hop: int


@slot_init
@dataclass(frozen=True, slots=True)
class Deliver:
    """Hand a packet addressed to this node to the local application."""

    packet: DataPacket


@slot_init
@dataclass(frozen=True, slots=True)
class Drop:
    """Discard a data packet, with the reason counted in the metrics."""

    packet: DataPacket
    reason: DropReason


@slot_init
@dataclass(frozen=True, slots=True)
class SetTimer:
    """Fire :class:`TimerExpired` with ``key`` at absolute time ``at_s``.

    Setting a key that is already pending replaces it.

    ``due``, if given, asks when the timer's work is due (absolute seconds, or None when
    there is none any more) without changing anything. It is the router's promise that,
    whenever ``due()`` returns a time later than the instant the timer fires, its answer to
    that :class:`TimerExpired` is exactly ``[SetTimer(key, due(), due)]``: the timer re-arms
    itself there. A driver may then re-arm it without waking the router (the simulator's
    :class:`~ugvnet.netsim.node.NodeDriver` does, for the neighbour-expiry timers: most timer
    events of a run with Hellos are a neighbour heard again before its expiry); a driver
    that ignores ``due`` hands every expiry to the router and gets the same actions. (A
    hint, not part of the timer: equality and repr leave it out.)
    """

    key: Hashable
    at_s: float
    due: Callable[[], float | None] | None = field(default=None, compare=False, repr=False)


@slot_init
@dataclass(frozen=True, slots=True)
class CancelTimer:
    """Cancel the pending timer with ``key`` (no-op if none)."""

    key: Hashable


Action = SendControl | SendData | Deliver | Drop | SetTimer | CancelTimer


class Router(ABC):
    """One node's routing-protocol state machine.

    ``stats`` holds protocol counters the driver reports (for example
    ``route_discoveries``, ``rreq_sent``, ``local_forwards``).
    """

    address: int
    stats: dict[str, int]

    @abstractmethod
    def start(self, now: float) -> list[Action]:
        """Actions at power-on (first Hello timer, ...)."""

    @abstractmethod
    def handle(self, now: float, event: Event) -> list[Action]:
        """Process one event at time ``now`` (seconds) and return the actions to carry out."""
