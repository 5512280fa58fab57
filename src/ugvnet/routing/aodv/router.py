"""The AODV state machine (RFC 3561), sans-IO: ``handle(now, event) -> actions``.

Everything that changes a node's AODV state happens in :class:`AodvRouter`; the tables it
keeps are in :mod:`.table`, the wire format in :mod:`.messages`, the constants in
:mod:`.params`. The router reads no clock and draws no random numbers: the driver passes
``now`` and adds broadcast jitter.

Section map (RFC 3561): route discovery and expanding ring search §6.3-6.4; RREQ
processing §6.5; RREP generation §6.6 (destination §6.6.1, intermediate §6.6.2,
gratuitous §6.6.3); RREP reception §6.7; RREP-ACK and blacklist §6.8; Hellos §6.9; link
breaks and RERR §6.10-6.11; local repair §6.12 (``local_repair``); the wait after a reboot
§6.13 (``start(now, after_reboot=True)``); sequence numbers §6.1; lifetimes §6.2;
extensions §9; constants §10. tests/routing/aodv/test_rfc3561_conformance.py checks each
MUST and SHOULD; docs/aodv.md lists the few not followed.

Extension points for protocols built on AODV (AODV-LocPred subclasses this class) are the
public methods in the "hooks" section below; each documents its default (RFC) behaviour.
Timer keys are tuples whose first element names the timer (``"hello"``, ``"discovery"``,
...); keys this class does not know go to :meth:`AodvRouter.on_timer`, so a subclass
should use tags of its own (e.g. ``("locpred.window", ...)``).

Data packets: headers are immutable (:class:`DataPacket`). The router takes a packet
once, when it arrives (from the application or a neighbour): it returns a new header with
itself appended to ``visited`` and, at a receiver, ``hops`` incremented and, at a forwarding
node, ``ttl`` decremented. That header is what it buffers, sends and delivers; after a
failed transmission the link-layer feedback brings the same header back, and the router
routes it again as it is.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Hashable
from dataclasses import dataclass, replace
from functools import partial
from typing import TypeVar

from ugvnet.routing.aodv.messages import (
    HELLO_INTERVAL_EXTENSION,
    Extensions,
    MessageError,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    decode,
    encode,
    hear_shared,
    is_hello,
    make_hello,
)
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.table import (
    ROUTE_VALID,
    NeighbourTable,
    RouteEntry,
    RouteState,
    RoutingTable,
    RreqCache,
    offers_fresher_route,
    seq_diff,
    seq_increment,
    seq_max,
)
from ugvnet.routing.base import (
    BROADCAST,
    Action,
    AppSend,
    CancelTimer,
    ControlReceived,
    DataPacket,
    DataReceived,
    Deliver,
    Drop,
    DropReason,
    Event,
    LinkFailure,
    LocationEstimate,
    Router,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)

MessageT = TypeVar("MessageT", Rreq, Rrep)

#: Counters in ``AodvRouter.stats`` (all start at 0).
STAT_NAMES = (
    "route_discoveries",  # discoveries started (one per destination, retries included)
    "route_discovery_failures",  # discoveries that gave up after RREQ_RETRIES
    "rreq_sent",  # RREQs originated (each ring / retry counts)
    "rreq_forwarded",
    "rreq_received",
    "rreq_duplicates",
    "rreq_rate_limited",  # originations deferred by RREQ_RATELIMIT
    "rreq_blacklisted",  # RREQs ignored because the sender is blacklisted
    "rrep_sent",  # RREPs originated (as destination or intermediate node)
    "rrep_forwarded",
    "rrep_gratuitous_sent",
    "rrep_received",
    "rrep_ack_sent",
    "rrep_ack_received",
    "rerr_sent",
    "rerr_received",
    "rerr_rate_limited",  # RERRs not sent because of RERR_RATELIMIT
    "hello_sent",
    "hello_received",
    "neighbours_lost",  # neighbours expired by Hello loss
    "link_failures",  # link-layer feedback events
    "blacklisted",  # neighbours put on the blacklist
    "data_originated",  # data packets this node sent as source (first transmission)
    "data_forwarded",
    "data_delivered",
    "data_buffered",  # packets that waited for a discovery
    "control_malformed",  # received control payloads that failed to decode
    "control_unknown_extension",  # discarded: an unknown extension of type >= 128 (§9)
    "local_repairs",  # local repairs started (§6.12)
    "local_repair_failures",  # local repairs that found no route in time
    "reboot_rerr_sent",  # RERRs broadcast for data received while waiting after reboot
)


def _entry_dest(entry: RouteEntry) -> int:
    return entry.dest


def _with_extensions(msg: MessageT, extensions: Extensions) -> MessageT:
    """``msg`` with ``extensions`` (the same object when they are unchanged)."""
    if extensions == msg.extensions:
        return msg
    # built field by field: dataclasses.replace costs about twice as much, and AODV-LocPred
    # changes the extensions of every RREQ it forwards
    if isinstance(msg, Rreq):
        return Rreq(  # type: ignore[return-value]
            msg.rreq_id,
            msg.dest,
            msg.dest_seq,
            msg.orig,
            msg.orig_seq,
            msg.hop_count,
            msg.join,
            msg.repair,
            msg.gratuitous,
            msg.destination_only,
            msg.unknown_seq,
            extensions,
        )
    return Rrep(  # type: ignore[return-value]
        msg.dest,
        msg.dest_seq,
        msg.orig,
        msg.lifetime_ms,
        msg.hop_count,
        msg.repair,
        msg.ack_required,
        msg.prefix_size,
        extensions,
    )


@dataclass(slots=True)
class Discovery:
    """A route discovery in progress for one destination (§6.3-6.4).

    ``ttl`` is the IP TTL of the last RREQ sent; ``retries`` counts RREQs sent with TTL
    NET_DIAMETER after the first one; ``deferred`` is true while the next RREQ waits for
    the RREQ rate limit. ``repair_hops`` is set for a local repair (§6.12): the hop count
    of the route that broke.
    """

    ttl: int
    retries: int = -1
    deferred: bool = False
    repair_hops: int | None = None


class AodvRouter(Router):
    """One node's AODV router (RFC 3561).

    Parameters
    ----------
    address:
        This node's index (its IPv4 address is ``messages.node_to_ipv4(address)``).
    params:
        Protocol constants; RFC defaults when omitted.

    Public state (read by drivers, tests and subclasses): ``routes`` (a
    :class:`~.table.RoutingTable`), ``neighbour_table``, ``seq`` (own sequence number),
    ``stats`` (counters, :data:`STAT_NAMES`), ``discoveries`` (destination ->
    :class:`Discovery`).
    """

    def __init__(self, address: int, params: AodvParams | None = None) -> None:
        p = params if params is not None else AodvParams()
        self.address = address
        self.params = p
        self.seq = 0
        self.rreq_id = 0
        self.stats: dict[str, int] = dict.fromkeys(STAT_NAMES, 0)
        self.routes = RoutingTable(p.delete_period_s)
        # ns-3's neighbour list replaces the §6.9 table with link_failure_scope = "neighbour-list"
        self._ns3_neighbours = p.link_failure_scope == "neighbour-list"
        self.neighbour_table = Ns3NeighbourList() if self._ns3_neighbours else NeighbourTable()
        if self._ns3_neighbours:  # (an instance attribute: no test on the default path)
            self._on_control = self._on_control_listed  # type: ignore[method-assign]
        self.rreq_cache = RreqCache(p.path_discovery_time_s)
        self.discoveries: dict[int, Discovery] = {}
        self.blacklist: dict[int, float] = {}  # neighbour -> blacklisted until (s)
        # destination -> (packet, deadline s, neighbour it came from or None at the source)
        self._buffer: dict[int, deque[tuple[DataPacket, float, int | None]]] = {}
        self._buffered = 0
        self._rreq_times: deque[float] = deque()
        self._rerr_times: deque[float] = deque()
        self._rate_waiting: deque[int] = deque()  # destinations whose RREQ waits
        self._last_broadcast_s = float("-inf")
        self._acks_pending: set[int] = set()
        self._reboot_until_s: float | None = None  # §6.13 waiting phase ends (None: over)
        self._known_extensions = frozenset(self.known_extension_types())
        # derived constants, computed once (hot paths)
        self._art = p.active_route_timeout_s
        self._hello_lifetime_s = p.hello_lifetime_s
        self._hello_lifetime_ms = round(p.hello_lifetime_s * 1000)
        self._delete_period_s = p.delete_period_s
        self._net_traversal_s = p.net_traversal_time_s
        self._ntt = p.node_traversal_time_s
        self._break_bumps_seq = p.seq_on_break == "rfc"  # §6.11 rule 1 (AodvParams)
        self._forward_every_rrep = p.rrep_forwarding == "every"  # §6.7 (AodvParams)
        self._hello_after_rreq = p.hello_deferral == "after-rreq"  # ns-3's Hello timer
        self._last_rreq_s = float("-inf")  # last RREQ originated or forwarded
        self._hello_fired_s = float("-inf")  # last Hello timer expiry
        # control_unicast = "via-route" (AodvParams): neighbour -> [(payload, ttl)] waiting
        self._control_via_route = p.control_unicast == "via-route"
        self._control_waiting: dict[int, list[tuple[bytes, int]]] = {}
        self._rerr_later: dict[int, list[bytes]] = {}  # precursor -> RERRs (via-route)
        # neighbour_route_update = "every-message" (AodvParams): ns-3's UpdateRouteToNeighbor
        self._ns3_neighbour_routes = p.neighbour_route_update == "every-message"
        self._ns3_rerr = p.rerr_scope == "every-entry"  # ns-3's RERR bookkeeping (AodvParams)
        # duplicates may skip decoding only when no subclass wants to see them
        self._fast_duplicates = type(self).on_duplicate_rreq is AodvRouter.on_duplicate_rreq

    # ================================================================== driver API
    def start(self, now: float, after_reboot: bool = False) -> list[Action]:
        """Arm the periodic Hello timer (unless Hellos are off).

        ``after_reboot``: the node lost its state in a reboot (§6.13). For DELETE_PERIOD
        it sends no RREQ, RREP or Hello and forwards no control packet (it still learns
        routes from them); data for other nodes is dropped with a broadcast RERR and
        restarts the wait; its own data waits in the buffer until the wait ends.
        """
        actions: list[Action] = []
        if after_reboot:
            self._reboot_until_s = now + self._delete_period_s
            actions.append(SetTimer(("reboot",), self._reboot_until_s))
        if self.params.hello_mode != "off":
            # hello_start_spread_s (AodvParams): node i's offset is frac(i * golden ratio)
            spread = self.params.hello_start_spread_s
            offset = (self.address * _GOLDEN_FRACTION) % 1.0 * spread if spread else 0.0
            actions.append(SetTimer(("hello",), now + offset))
        return actions

    def waiting_after_reboot(self, now: float) -> bool:
        """Whether the §6.13 waiting phase is still on at ``now``."""
        return self._reboot_until_s is not None and now < self._reboot_until_s

    def handle(self, now: float, event: Event) -> list[Action]:
        """Process one event at ``now`` (seconds) and return the actions to carry out."""
        # most frequent first: receptions, then timers (neighbour expiry, Hellos); the
        # exact-type tests are cheaper than isinstance (no call) and cover the simulator's
        # events, the isinstance chain below keeps subclasses working
        if type(event) is ControlReceived:
            return self._on_control(now, event)
        if type(event) is TimerExpired:
            return self._on_timer(now, event.key)
        if isinstance(event, ControlReceived):
            return self._on_control(now, event)
        if isinstance(event, TimerExpired):
            return self._on_timer(now, event.key)
        if isinstance(event, DataReceived):
            return self._on_data(now, event.packet, event.sender)
        if isinstance(event, AppSend):
            return self._on_app_send(now, event.packet)
        if isinstance(event, LinkFailure):
            return self._on_link_failure(now, event)
        if isinstance(event, LocationEstimate):
            return self.on_location_estimate(now, event)
        raise TypeError(f"AODV router {self.address}: unknown event {event!r}")

    # ================================================================== hooks
    def on_first_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        """The first copy of an RREQ (a new (originator, RREQ ID)) arrived from ``sender``.

        Default (RFC): process it at once with :meth:`process_rreq`. A subclass that wants
        to choose among several copies can record it, set a timer of its own and call
        :meth:`process_rreq` later with the copy it prefers (the duplicate cache already
        holds the RREQ, so later copies come to :meth:`on_duplicate_rreq`).
        """
        return self.process_rreq(now, rreq, sender, ttl)

    def on_duplicate_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        """A later copy of an RREQ already seen within PATH_DISCOVERY_TIME.

        Default (RFC §6.5): silently discard it.
        """
        return []

    def should_update_route(
        self,
        now: float,
        entry: RouteEntry | None,
        seq: int | None,
        hop_count: int,
        next_hop: int,
        message: Rreq | Rrep,
    ) -> bool:
        """Whether route information from ``message`` (received from ``next_hop``,
        ``hop_count`` hops, destination sequence number ``seq`` or None if unknown) should
        replace ``entry``. Used for the reverse route of an RREQ and the forward route of
        an RREP (also at the originator when several RREPs arrive).

        Default: the RFC's freshness rule (:func:`~.table.offers_fresher_route`). An
        override must not accept older sequence numbers than the entry's, or loop freedom
        is lost.
        """
        return offers_fresher_route(entry, seq, hop_count, now)

    def forward_without_route(
        self,
        now: float,
        packet: DataPacket,
        came_from: int | None,
        broken_next_hop: int | None,
    ) -> list[Action]:
        """A data packet for another node has no valid route here.

        ``came_from`` is the neighbour it came from (None if this node originated it).
        ``broken_next_hop`` is set when the link to that next hop failed while sending
        this very packet (link-layer feedback); the routes through it have just been
        invalidated and their precursors told (§6.11 case i).

        Default (RFC): at the source, buffer the packet and discover a route; at an
        intermediate node, drop it (``link_break`` if a route to the destination existed,
        else ``no_route``) and, unless the RERR of case (i) was just sent, send a RERR for
        the destination to ``came_from`` (§6.11 case ii), so that the upstream node stops
        using us. A subclass may forward the packet instead (use :meth:`send_data`) and
        fall back to this default when it has no better option.
        """
        if came_from is None:
            return self.buffer_for_discovery(now, packet)
        disc = self.discoveries.get(packet.dst)
        if disc is not None and disc.repair_hops is not None:  # §6.12: buffer while repairing
            return self._buffer_packet(now, packet, came_from)
        actions: list[Action] = []
        entry = self.routes.get(packet.dst, now)
        if broken_next_hop is None:
            if entry is not None:
                # §6.11: "If a data packet is received for an invalid route, the Lifetime
                # field is updated to current time plus DELETE_PERIOD."
                entry.lifetime_s = now + self._delete_period_s
            if self._rerr_allowed(now):
                if entry is not None and entry.valid_seq and self._break_bumps_seq:
                    entry.dest_seq = seq_increment(entry.dest_seq)  # §6.11 rule 1, case (ii)
                seq = entry.dest_seq if entry is not None and entry.valid_seq else 0
                if self._ns3_rerr:
                    actions += self._ns3_rerr_no_route(now, packet, seq)
                else:
                    actions += self._send_rerr(now, [(packet.dst, seq)], {came_from})
            else:
                self.stats["rerr_rate_limited"] += 1
        had_route = broken_next_hop is not None or entry is not None
        actions.append(Drop(packet, DropReason.LINK_BREAK if had_route else DropReason.NO_ROUTE))
        return actions

    def on_hello(self, now: float, sender: int, hello: Rrep) -> list[Action]:
        """A Hello from ``sender`` was processed (neighbour and route updated).

        ``hello.extensions`` holds what the sender put there (:meth:`hello_extensions`).
        Default: nothing more.
        """
        return []

    def known_extension_types(self) -> set[int]:
        """Extension types this router understands. A received message carrying another
        type >= 128 is discarded, since §9 says such types "may NOT be skipped"; unknown
        types below 128 are skipped. Default: the Hello Interval extension (type 1). A
        subclass adds its own types to the parent's set."""
        return {HELLO_INTERVAL_EXTENSION}

    def on_rerr(self, now: float, rerr: Rerr, sender: int) -> list[Action]:
        """A RERR from ``sender`` arrived, before AODV processes it (§6.11 case iii).
        Default: nothing."""
        return []

    def report_link_break(self, now: float, neighbour: int) -> bool:
        """Whether to send the RERR of §6.11 case (i) for the routes through the lost
        ``neighbour`` now. Default (RFC): yes. A subclass that keeps forwarding without
        those routes may stay silent (the routes are invalidated either way)."""
        return True

    def on_neighbour_lost(self, now: float, neighbour: int) -> list[Action]:
        """``neighbour`` was declared lost (Hello loss or link-layer feedback), just
        before the routes through it are invalidated. Default: nothing more."""
        return []

    def hello_extensions(self, now: float) -> Extensions:
        """Extensions to append to the Hello sent at ``now``. Default: none."""
        return ()

    def outgoing_rreq_extensions(
        self, now: float, rreq: Rreq, received_from: int | None
    ) -> Extensions:
        """Extensions of an RREQ about to be broadcast: originated here
        (``received_from`` None) or forwarded (``rreq`` already carries the received
        extensions, hop count incremented). Default: none when originating, the received
        ones unchanged when forwarding."""
        return rreq.extensions if received_from is not None else ()

    def outgoing_rrep_extensions(
        self, now: float, rrep: Rrep, received_from: int | None, next_hop: int
    ) -> Extensions:
        """Extensions of an RREP about to be unicast to ``next_hop``: generated here
        (``received_from`` None) or forwarded. Default as for RREQs."""
        return rrep.extensions if received_from is not None else ()

    def on_location_estimate(self, now: float, event: LocationEstimate) -> list[Action]:
        """The node's own position estimate. AODV ignores it."""
        return []

    def on_timer(self, now: float, key: Hashable) -> list[Action]:
        """A timer whose key this class did not set (a subclass's). Default: ignore."""
        return []

    def current_neighbours(self, now: float) -> dict[int, float]:
        """Neighbours heard (Hello, then any packet) and not yet lost at ``now`` -> the
        time each was last heard, in ascending neighbour order."""
        return self.neighbour_table.current(now)

    # ================================================================== helpers for hooks
    def repoint_route(self, now: float, dest: int, next_hop: int, hop_count: int) -> bool:
        """Send the valid route to ``dest`` through neighbour ``next_hop`` with
        ``hop_count`` hops, keeping its sequence number and lifetime: a subclass's choice
        between equally fresh paths (AODV-LocPred's better RREQ copy). False, and no
        change, when there is no valid route to ``dest``."""
        entry = self.routes.valid(dest, now)
        if entry is None:
            return False
        self.routes.set_next_hop(entry, next_hop)
        entry.hop_count = hop_count
        return True

    def process_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        """Handle an accepted RREQ (§6.5-6.6): reverse route, then reply or re-broadcast."""
        p = self.params
        hop = rreq.hop_count + 1
        rev = self.routes.get(rreq.orig, now)
        min_life = now + 2 * self._net_traversal_s - 2 * hop * self._ntt
        if self.should_update_route(now, rev, rreq.orig_seq, hop, sender, rreq):
            if rev is None:
                rev = RouteEntry(rreq.orig, rreq.orig_seq, True, ROUTE_VALID, hop, sender, min_life)
                self.routes.put(rev)
            else:
                rev.dest_seq = (
                    rreq.orig_seq if not rev.valid_seq else seq_max(rev.dest_seq, rreq.orig_seq)
                )
                rev.valid_seq = True
                rev.lifetime_s = max(rev.lifetime_s, min_life) if rev.is_valid(now) else min_life
                rev.state = ROUTE_VALID
                self.routes.set_next_hop(rev, sender)
                rev.hop_count = hop
        elif rev is not None:
            # §6.5: "Whenever a RREQ message is received, the Lifetime of the reverse route
            # entry ... is set to be the maximum of (ExistingLifetime, MinimalLifetime)".
            rev.lifetime_s = max(rev.lifetime_s, min_life)
        actions = self._route_available(now, rreq.orig)
        if self.waiting_after_reboot(now):
            # §6.13: learn, but neither answer nor forward; a request for us carries the
            # largest sequence number seen for us, which becomes ours.
            if rreq.dest == self.address and not rreq.unknown_seq:
                self.seq = seq_max(self.seq, rreq.dest_seq)
            return actions
        rev = self.routes.valid(rreq.orig, now)
        if rev is None:  # stale copy and no usable reverse route: cannot answer
            return actions

        if rreq.dest == self.address:  # §6.6.1
            if not rreq.unknown_seq:
                self.seq = seq_max(self.seq, rreq.dest_seq)
            my_route_timeout_s = p.my_route_timeout_s
            assert my_route_timeout_s is not None  # resolved by AodvParams' validator
            rrep = Rrep(
                dest=self.address,
                dest_seq=self.seq,
                orig=rreq.orig,
                lifetime_ms=round(my_route_timeout_s * 1000),
                hop_count=0,
            )
            self.stats["rrep_sent"] += 1
            actions += self._send_rrep(now, rrep, rev.next_hop, None, rev.hop_count)
            return actions

        fwd = self.routes.valid(rreq.dest, now)
        if (
            fwd is not None
            and not rreq.destination_only
            and fwd.valid_seq
            and fwd.next_hop != sender  # the answer would point the sender at itself
            and (rreq.unknown_seq or seq_diff(fwd.dest_seq, rreq.dest_seq) >= 0)
        ):  # §6.6.2: an intermediate node answers from a fresh-enough route
            self.routes.add_precursor(fwd, rev.next_hop)
            self.routes.add_precursor(rev, fwd.next_hop)
            rrep = _rrep_from_route(now, fwd, rreq.dest, rreq.orig)
            if fwd.hop_count == 1 and p.rrep_ack_for_neighbour:  # ns-3 (AodvParams)
                rrep = replace(rrep, ack_required=True)
            self.stats["rrep_sent"] += 1
            actions += self._send_rrep(now, rrep, rev.next_hop, None, rev.hop_count)
            if rreq.gratuitous:  # §6.6.3: tell the destination the way to the originator
                grat = _rrep_from_route(now, rev, rreq.orig, rreq.dest)
                self.stats["rrep_gratuitous_sent"] += 1
                actions += self._send_rrep(now, grat, fwd.next_hop, None, fwd.hop_count)
            return actions

        if ttl > 1 and hop <= 255:  # §6.5: re-broadcast with TTL - 1
            dest_seq, unknown = rreq.dest_seq, rreq.unknown_seq
            known = self.routes.get(rreq.dest, now)
            if (
                known is not None
                and known.valid_seq
                and (unknown or seq_diff(known.dest_seq, dest_seq) > 0)
            ):
                dest_seq, unknown = known.dest_seq, False
            out = Rreq(
                rreq.rreq_id,
                rreq.dest,
                dest_seq,
                rreq.orig,
                rreq.orig_seq,
                hop,
                rreq.join,
                rreq.repair,
                rreq.gratuitous,
                rreq.destination_only,
                unknown,
                rreq.extensions,
            )
            out = _with_extensions(out, self.outgoing_rreq_extensions(now, out, sender))
            self.stats["rreq_forwarded"] += 1
            self._last_broadcast_s = self._last_rreq_s = now
            actions.append(SendControl(encode(out), BROADCAST, ttl - 1))
        return actions

    def send_data(
        self, now: float, packet: DataPacket, next_hop: int, came_from: int | None
    ) -> list[Action]:
        """Transmit ``packet`` (the header this node holds) to neighbour ``next_hop`` and
        refresh the lifetimes of the routes it uses (§6.2: destination, next hop, source
        and previous hop get at least ACTIVE_ROUTE_TIMEOUT)."""
        until = now + self._art
        for dest in (packet.dst, next_hop, packet.src, came_from):
            if dest is None or dest == self.address:
                continue
            entry = self.routes.valid(dest, now)
            if entry is not None:
                if entry.lifetime_s < until:
                    entry.lifetime_s = until
                entry.active_until_s = until
        if came_from is None:
            self.stats["data_originated"] += 1
        else:
            self.stats["data_forwarded"] += 1
            if self._ns3_neighbours:  # ns-3's Forwarding: next hop, next hop to the source
                listed = self._ns3_list_forwarding(now, packet, next_hop)
                return [*listed, SendData(packet, next_hop)]
        return [SendData(packet, next_hop)]

    def buffer_for_discovery(self, now: float, packet: DataPacket) -> list[Action]:
        """Queue an originated packet until a route to its destination is found, and
        start a discovery if none is running. A full buffer drops the new packet
        (``buffer_overflow``)."""
        p = self.params
        if self._buffered >= p.buffer_packets:  # still discover, for the packets to come
            return [
                Drop(packet, DropReason.BUFFER_OVERFLOW),
                *self.start_discovery(now, packet.dst),
            ]
        return self._buffer_packet(now, packet, None) + self.start_discovery(now, packet.dst)

    def _buffer_packet(self, now: float, packet: DataPacket, came_from: int | None) -> list[Action]:
        """Queue ``packet`` (FIFO, §6.3) until a route to its destination appears."""
        if self._buffered >= self.params.buffer_packets:
            return [Drop(packet, DropReason.BUFFER_OVERFLOW)]
        queue = self._buffer.get(packet.dst)
        actions: list[Action] = []
        deadline = now + self.params.buffer_timeout_s
        if queue is None:
            queue = self._buffer[packet.dst] = deque()
            actions.append(SetTimer(("buffer", packet.dst), deadline))
        queue.append((packet, deadline, came_from))
        self._buffered += 1
        self.stats["data_buffered"] += 1
        return actions

    def start_discovery(self, now: float, dest: int) -> list[Action]:
        """Start a route discovery for ``dest`` unless one is running (§6.3). During the
        §6.13 wait after a reboot nothing starts; the buffered destinations are discovered
        when the wait ends."""
        if dest in self.discoveries or self.waiting_after_reboot(now):
            return []
        self.stats["route_discoveries"] += 1
        p = self.params
        entry = self.routes.get(dest, now)
        # §6.4: a route lost earlier starts the ring at its last hop count + TTL_INCREMENT
        lost = entry is not None and entry.state is not RouteState.VALID
        ttl = p.first_ring_ttl(entry.hop_count if entry is not None and lost else None)
        disc = Discovery(ttl=ttl, retries=0 if ttl >= p.net_diameter else -1)
        self.discoveries[dest] = disc
        return self._send_rreq(now, dest, disc)

    # ================================================================== events
    def _on_control_listed(self, now: float, event: ControlReceived) -> list[Action]:
        """:meth:`_on_control` under ``link_failure_scope = "neighbour-list"``: ns-3's
        ``RouteInput`` sees a datagram before its AODV does
        (:meth:`_ns3_list_unicast_sender`)."""
        listed = self._ns3_list_unicast_sender(now, event)
        actions = type(self)._on_control(self, now, event)
        return listed + actions if listed else actions

    def _on_control(self, now: float, event: ControlReceived) -> list[Action]:
        sender = event.sender
        if self._ns3_neighbour_routes:  # ns-3's RecvAodv, before it parses the message
            self._ns3_update_route_to_neighbour(now, sender)
        # decoded and classified once per transmission, shared by all its receivers
        heard = hear_shared(event.payload)
        if self._fast_duplicates:
            key = heard.rreq_key
            if key is not None and (
                key[0] == self.address or self.rreq_cache.seen(key[0], key[1], now)
            ):  # a duplicate RREQ, handled without the message (same effects as below)
                self.neighbour_table.refresh(sender, now, self._hello_lifetime_s)
                if self._rreq_prelude(now, sender):
                    self.stats["rreq_duplicates"] += 1
                return []
        msg = heard.message
        if msg is None:
            self.stats["control_malformed"] += 1
            return []
        if heard.unskippable and not heard.unskippable <= self._known_extensions:
            # §9: "Extensions with types between 128 and 255 may NOT be skipped"
            self.neighbour_table.refresh(sender, now, self._hello_lifetime_s)
            self.stats["control_unknown_extension"] += 1
            return []
        if heard.hello_of == sender:  # most receptions: refreshes the neighbour itself
            return self._recv_hello(now, msg, sender)  # type: ignore[arg-type]
        self.neighbour_table.refresh(sender, now, self._hello_lifetime_s)
        if isinstance(msg, Rreq):
            return self._recv_rreq(now, msg, sender, event.ttl)
        if isinstance(msg, Rrep):
            return self._recv_rrep(now, msg, sender, event.ttl)
        if isinstance(msg, Rerr):
            return self._recv_rerr(now, msg, sender)
        return self._recv_rrep_ack(now, msg, sender)

    def _on_data(self, now: float, packet: DataPacket, sender: int) -> list[Action]:
        self.neighbour_table.refresh(sender, now, self._hello_lifetime_s)
        if packet.dst == self.address:
            until = now + self._art
            for dest in (packet.src, sender):  # §6.2: keep the way back alive too
                entry = self.routes.valid(dest, now)
                if entry is not None:
                    entry.lifetime_s = max(entry.lifetime_s, until)
                    entry.active_until_s = until
            self.stats["data_delivered"] += 1
            visited = packet.visited + (self.address,)
            arrived = packet.with_routing(packet.ttl, packet.hops + 1, visited, packet.local_hops)
            if self._ns3_neighbours:  # ns-3's RouteInput: the next hop to the source
                back = self.routes.valid(packet.src, now)
                if back is not None:
                    return [*self._ns3_list(back.next_hop, now, self._art), Deliver(arrived)]
            return [Deliver(arrived)]
        if self.waiting_after_reboot(now):
            return self._reboot_data(now, packet)
        if packet.ttl <= 1:
            return [Drop(packet, DropReason.TTL_EXPIRED)]
        held = packet.with_routing(
            packet.ttl - 1, packet.hops + 1, packet.visited + (self.address,), packet.local_hops
        )
        return self._route_data(now, held, sender)

    def _reboot_data(self, now: float, packet: DataPacket) -> list[Action]:
        """§6.13: data for another node during the wait: broadcast a RERR for its
        destination (§6.11) and restart the wait."""
        assert self._reboot_until_s is not None
        self._reboot_until_s = now + self._delete_period_s
        actions: list[Action] = [SetTimer(("reboot",), self._reboot_until_s)]
        entry = self.routes.get(packet.dst, now)
        seq = entry.dest_seq if entry is not None and entry.valid_seq else 0
        sent = self._send_rerr(now, [(packet.dst, seq)], set())  # no precursor: broadcast
        self.stats["reboot_rerr_sent"] += len(sent)
        actions += sent
        actions.append(Drop(packet, DropReason.NO_ROUTE))
        return actions

    def _on_app_send(self, now: float, packet: DataPacket) -> list[Action]:
        if packet.dst == self.address:
            return [Deliver(packet)]
        if packet.dst == BROADCAST:
            raise ValueError(f"node {self.address}: AODV routes unicast data only (dst BROADCAST)")
        packet = packet.with_routing(
            packet.ttl, packet.hops, packet.visited + (self.address,), packet.local_hops
        )
        entry = self.routes.valid(packet.dst, now)
        if entry is not None:  # (a route may have appeared without ending a discovery yet)
            return self._route_available(now, packet.dst) + self.send_data(
                now, packet, entry.next_hop, None
            )
        if packet.dst in self.discoveries:  # a discovery is already running: wait for it
            return self.buffer_for_discovery(now, packet)
        return self.forward_without_route(now, packet, None, None)

    def _route_data(self, now: float, packet: DataPacket, came_from: int | None) -> list[Action]:
        entry = self.routes.valid(packet.dst, now)
        if entry is not None:
            return self.send_data(now, packet, entry.next_hop, came_from)
        return self.forward_without_route(now, packet, came_from, None)

    def _on_link_failure(self, now: float, event: LinkFailure) -> list[Action]:
        self.stats["link_failures"] += 1
        if self._ns3_neighbours:
            return self._listed_link_failure(now, event)
        neighbour = event.next_hop
        actions: list[Action] = []
        if event.payload is not None:
            try:
                msg = decode(event.payload)
            except MessageError:
                msg = None
            if isinstance(msg, Rrep) and not is_hello(msg, self.address):
                actions += self._blacklist(now, neighbour)  # §6.8: the RREP did not get through
        packet = event.packet
        came_from: int | None = None
        if packet is not None and packet.src != self.address and len(packet.visited) > 1:
            # the header comes back as this node sent it: it is the last visited node
            came_from = packet.visited[-2]
        repair = self._repairable(now, packet, came_from, neighbour)
        actions += self._lose_neighbour(now, neighbour, repair)
        if packet is not None and repair is not None:
            return actions + self._start_repair(now, packet, came_from, repair)
        if packet is not None:
            entry = self.routes.valid(packet.dst, now)
            if entry is not None:  # another valid route exists (e.g. learnt meanwhile)
                actions += self.send_data(now, packet, entry.next_hop, came_from)
            else:
                actions += self.forward_without_route(now, packet, came_from, neighbour)
        return actions

    def _on_timer(self, now: float, key: Hashable) -> list[Action]:
        parts = key if isinstance(key, tuple) else ()
        tag = parts[0] if parts else None
        if tag == "neighbour":  # the most frequent: one per neighbour and Hello lifetime
            return self._neighbour_timer(now, parts[1], key)
        if tag == "hello":
            return self._hello_timer(now)
        if tag == "discovery":
            return self._discovery_timer(now, parts[1])
        if tag == "buffer":
            return self._buffer_timer(now, parts[1])
        if tag == "rreq_rate":
            return self._rate_timer(now)
        if tag == "ns3_purge":
            return self._ns3_purge(now)
        if tag == "reboot":
            return self._reboot_timer(now)
        if tag == "rerr_later":  # control_unicast = "via-route"
            return self._rerr_timer(now, parts[1])
        if tag == "rrep_ack":
            neighbour = parts[1]
            if neighbour in self._acks_pending:  # §6.8: no RREP-ACK in NEXT_HOP_WAIT
                self._acks_pending.discard(neighbour)
                return self._blacklist(now, neighbour)
            return []
        return self.on_timer(now, key)

    # ================================================================== RREQ (§6.3-6.5)
    def _rreq_rate_limited(self, now: float) -> bool:
        times = self._rreq_times
        while times and times[0] <= now - 1.0:
            times.popleft()
        return len(times) >= self.params.rreq_ratelimit

    def _send_rreq(self, now: float, dest: int, disc: Discovery) -> list[Action]:
        p = self.params
        if self._rreq_rate_limited(now):  # §6.3: at most RREQ_RATELIMIT originations per s
            self.stats["rreq_rate_limited"] += 1
            disc.deferred = True
            first_wait = not self._rate_waiting
            self._rate_waiting.append(dest)
            if first_wait:
                return [SetTimer(("rreq_rate",), self._rreq_times[0] + 1.0)]
            return []
        disc.deferred = False
        self._rreq_times.append(now)
        self.seq = seq_increment(self.seq)  # §6.1: before originating a discovery
        self.rreq_id = seq_increment(self.rreq_id)
        # §6.4: an entry waiting for an RREP keeps its sequence number and hop count
        self.routes.hold(dest, now + 2 * self._net_traversal_s, now)
        entry = self.routes.get(dest, now)
        known = entry is not None and entry.valid_seq
        rreq = Rreq(
            rreq_id=self.rreq_id,
            dest=dest,
            dest_seq=entry.dest_seq if entry is not None and known else 0,
            orig=self.address,
            orig_seq=self.seq,
            hop_count=0,
            gratuitous=p.gratuitous_rrep and disc.repair_hops is None,
            destination_only=p.destination_only and disc.repair_hops is None,
            unknown_seq=not known,
        )
        rreq = _with_extensions(rreq, self.outgoing_rreq_extensions(now, rreq, None))
        self.rreq_cache.add(self.address, self.rreq_id, now)
        self.stats["rreq_sent"] += 1
        self._last_broadcast_s = self._last_rreq_s = now
        # §6.4 expanding ring, §6.3 binary exponential backoff at full range
        wait = p.rreq_wait_s(disc.ttl, max(disc.retries, 0))
        return [
            SendControl(encode(rreq), BROADCAST, disc.ttl),
            SetTimer(("discovery", dest), now + wait),
        ]

    def _rate_timer(self, now: float) -> list[Action]:
        actions: list[Action] = []
        while self._rate_waiting:
            if self._rreq_rate_limited(now):
                actions.append(SetTimer(("rreq_rate",), self._rreq_times[0] + 1.0))
                break
            dest = self._rate_waiting.popleft()
            disc = self.discoveries.get(dest)
            if disc is not None and disc.deferred:
                actions += self._send_rreq(now, dest, disc)
        return actions

    def _discovery_timer(self, now: float, dest: int) -> list[Action]:
        disc = self.discoveries.get(dest)
        if disc is None:
            return []
        if self.routes.valid(dest, now) is not None:
            return self._route_available(now, dest)
        if disc.repair_hops is not None:
            return self._repair_failed(now, dest)
        p = self.params
        if disc.ttl >= p.net_diameter:
            if disc.retries >= p.rreq_retries:  # §6.3: give up
                del self.discoveries[dest]
                self._control_waiting.pop(dest, None)  # (control_unicast = "via-route")
                self.stats["route_discovery_failures"] += 1
                return self._flush_buffer(now, dest, DropReason.NO_ROUTE)
            disc.retries += 1
        else:  # §6.4: next ring, NET_DIAMETER once past TTL_THRESHOLD
            disc.ttl = p.next_ring_ttl(disc.ttl)
            if disc.ttl >= p.net_diameter:
                disc.retries = 0
        return self._send_rreq(now, dest, disc)

    # ================================================================== local repair (§6.12)
    def _repairable(
        self, now: float, packet: DataPacket | None, came_from: int | None, neighbour: int
    ) -> int | None:
        """The destination to repair locally after the link to ``neighbour`` failed under
        ``packet``, or None: only with ``local_repair``, at an intermediate node, for a
        valid route through that neighbour at most MAX_REPAIR_TTL hops long."""
        if not self.params.local_repair or packet is None or came_from is None:
            return None
        if self.waiting_after_reboot(now) or packet.dst in self.discoveries:
            return None
        entry = self.routes.valid(packet.dst, now)
        if entry is None or entry.next_hop != neighbour:
            return None
        return packet.dst if entry.hop_count <= self.params.max_repair_ttl else None

    def _start_repair(
        self, now: float, packet: DataPacket, came_from: int | None, dest: int
    ) -> list[Action]:
        """Buffer ``packet`` and broadcast the repair RREQ with IP TTL
        max(MIN_REPAIR_TTL, 0.5 * #hops) + LOCAL_ADD_TTL, MIN_REPAIR_TTL the last known hop
        count and #hops the distance back to the packet's source (rounded up)."""
        p = self.params
        entry = self.routes.get(dest, now)
        assert entry is not None  # just invalidated by _lose_neighbour, not deleted
        entry.state = RouteState.REPAIRING
        to_src = self.routes.valid(packet.src, now)
        hops_back = to_src.hop_count if to_src is not None else max(packet.hops, 1)
        ttl = max(entry.hop_count, math.ceil(0.5 * hops_back)) + p.local_add_ttl
        disc = Discovery(ttl=min(ttl, p.net_diameter), repair_hops=entry.hop_count)
        self.discoveries[dest] = disc
        self.stats["local_repairs"] += 1
        return self._buffer_packet(now, packet, came_from) + self._send_rreq(now, dest, disc)

    def _repair_failed(self, now: float, dest: int) -> list[Action]:
        """No route within the repair's wait: §6.11 case (i) for ``dest`` after all."""
        del self.discoveries[dest]
        self.stats["local_repair_failures"] += 1
        actions: list[Action] = []
        entry = self.routes.get(dest, now)
        if entry is not None and not entry.is_valid(now):
            entry.state = RouteState.INVALID
            entry.lifetime_s = now + self._delete_period_s
            actions += self._rerr_for_entries(now, [entry])
        return actions + self._flush_buffer(now, dest, DropReason.LINK_BREAK)

    # ================================================================== reboot (§6.13)
    def _reboot_timer(self, now: float) -> list[Action]:
        """The wait may be over (a stale timer fires early when the wait was restarted):
        then discover the destinations whose data waited."""
        if self._reboot_until_s is None or now < self._reboot_until_s:
            return []
        self._reboot_until_s = None
        actions: list[Action] = []
        for dest in sorted(self._buffer):
            actions += self.start_discovery(now, dest)
        return actions

    def _rreq_prelude(self, now: float, sender: int) -> bool:
        """Common start of RREQ reception; False if ``sender`` is blacklisted (§6.8)."""
        self.stats["rreq_received"] += 1
        until = self.blacklist.get(sender) if self.blacklist else None  # (usually empty)
        if until is not None:
            if until >= now:  # §6.8: ignore RREQs from blacklisted neighbours
                self.stats["rreq_blacklisted"] += 1
                return False
            del self.blacklist[sender]
        if not self._ns3_neighbour_routes:
            self._touch_neighbour_route(now, sender)
        return True

    def _recv_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        if not self._rreq_prelude(now, sender):
            return []
        if rreq.orig == self.address or self.rreq_cache.seen(rreq.orig, rreq.rreq_id, now):
            self.stats["rreq_duplicates"] += 1
            return self.on_duplicate_rreq(now, rreq, sender, ttl)
        self.rreq_cache.add(rreq.orig, rreq.rreq_id, now)
        if self._ns3_neighbour_routes:
            return self._ns3_first_rreq(now, rreq, sender, ttl)
        if self._ns3_neighbours:  # ns-3's RecvRequest lists the sender of a first RREQ
            listed = self._ns3_list(sender, now, self._hello_lifetime_s)
            return listed + self.on_first_rreq(now, rreq, sender, ttl)
        return self.on_first_rreq(now, rreq, sender, ttl)

    # ================================================================== RREP (§6.6-6.8)
    def _send_rrep(
        self, now: float, rrep: Rrep, next_hop: int, received_from: int | None, hops: int
    ) -> list[Action]:
        """Unicast ``rrep`` to ``next_hop`` with IP TTL ``hops``, the distance to the node
        it is for: implementations that forward an RREP as an IP packet (ns-3 drops one it
        must forward with TTL < 2) then pass it all the way."""
        actions: list[Action] = []
        if self.params.rrep_ack_required:
            rrep = replace(rrep, ack_required=True)
            self._acks_pending.add(next_hop)
            actions.append(SetTimer(("rrep_ack", next_hop), now + self.params.next_hop_wait_s))
        rrep = _with_extensions(
            rrep, self.outgoing_rrep_extensions(now, rrep, received_from, next_hop)
        )
        if self._control_via_route:
            return actions + self._unicast_via_route(now, encode(rrep), next_hop, hops)
        actions.append(SendControl(encode(rrep), next_hop, max(1, min(hops, 255)), jitter=False))
        return actions

    def _recv_rrep(self, now: float, rrep: Rrep, sender: int, ttl: int) -> list[Action]:
        self.stats["rrep_received"] += 1
        actions: list[Action] = []
        if not self._ns3_neighbour_routes:
            self._touch_neighbour_route(now, sender)
        if rrep.ack_required:  # §6.8
            self.stats["rrep_ack_sent"] += 1
            if self._control_via_route:
                actions += self._unicast_via_route(now, encode(RrepAck()), sender, 1)
            else:
                actions.append(SendControl(encode(RrepAck()), sender, 1, jitter=False))
        if rrep.dest == self.address or rrep.hop_count >= 255:
            return actions
        hop = rrep.hop_count + 1
        fwd = self.routes.get(rrep.dest, now)
        lifetime = now + rrep.lifetime_ms / 1000.0
        used = True  # the RREP created, updated or confirmed our route to its destination
        if not self.should_update_route(now, fwd, rrep.dest_seq, hop, sender, rrep):
            if _confirms(fwd, rrep.dest_seq, hop, sender, now):
                assert fwd is not None  # _confirms holds only for an existing entry
                # §6.7 forwards an RREP only for a route "created or updated"; this one is
                # the route we hold already (typically a Hello route to the RREP's
                # destination): refresh it and forward, or a D-flag discovery never ends.
                fwd.lifetime_s = max(fwd.lifetime_s, lifetime)
            elif self._forward_every_rrep and fwd is not None:
                used = False  # ns-3 3.44 forwards it all the same (AodvParams)
            else:
                return actions
        elif fwd is None:
            fwd = RouteEntry(
                rrep.dest, rrep.dest_seq, True, RouteState.VALID, hop, sender, lifetime
            )
            self.routes.put(fwd)
        else:
            fwd.dest_seq, fwd.valid_seq, fwd.state = rrep.dest_seq, True, RouteState.VALID
            self.routes.set_next_hop(fwd, sender)
            fwd.hop_count, fwd.lifetime_s = hop, lifetime
            if self._ns3_rerr:  # ns-3's RecvReply replaces the entry: no precursors
                self.routes.clear_precursors(fwd)
        if used:
            fwd.active_until_s = now + self._art
        if rrep.orig == self.address or self.waiting_after_reboot(now):  # §6.13: no forwarding
            return actions + self._route_available(now, rrep.dest)
        rev = self.routes.valid(rrep.orig, now)
        if rev is None and self.params.rrep_via_invalid_reverse_route:
            # ns-3's RecvReply (AodvParams): any entry will do unless we search for orig
            rev = None if rrep.orig in self.discoveries else self.routes.get(rrep.orig, now)
        if rev is None:  # the reverse route expired: the RREP cannot go on
            return actions + self._route_available(now, rrep.dest)
        # §6.7 precursors: upstream node uses us towards dest, downstream towards orig
        if used or fwd.is_valid(now):
            self.routes.add_precursor(fwd, rev.next_hop)
        self.routes.add_precursor(rev, sender)
        toward_dest = self.routes.valid(sender, now)
        if toward_dest is not None:
            self.routes.add_precursor(toward_dest, rev.next_hop)
        rev.lifetime_s = max(rev.lifetime_s, now + self._art)
        rev.active_until_s = now + self._art
        out_ttl = rev.hop_count
        if self.params.rrep_via_invalid_reverse_route:
            # ns-3's RecvReply (AodvParams): the IP TTL bounds the RREP's path, which an
            # invalid reverse route could otherwise send round a loop
            if ttl < 2:
                return actions + self._route_available(now, rrep.dest)
            out_ttl = ttl - 1
        out = Rrep(  # replace(rrep, hop_count=hop, ack_required=False), field by field
            rrep.dest,
            rrep.dest_seq,
            rrep.orig,
            rrep.lifetime_ms,
            hop,
            rrep.repair,
            False,
            rrep.prefix_size,
            rrep.extensions,
        )
        self.stats["rrep_forwarded"] += 1
        actions += self._send_rrep(now, out, rev.next_hop, sender, out_ttl)
        actions += self._route_available(now, rrep.dest)
        return actions

    def _recv_rrep_ack(self, now: float, ack: RrepAck, sender: int) -> list[Action]:
        self.stats["rrep_ack_received"] += 1
        if self._ns3_neighbour_routes:  # ns-3's RecvReplyAck marks the entry valid
            entry = self.routes.get(sender, now)
            if entry is not None:
                entry.state = ROUTE_VALID
        if sender in self._acks_pending:
            self._acks_pending.discard(sender)
            return [CancelTimer(("rrep_ack", sender))]
        return []

    def _blacklist(self, now: float, neighbour: int) -> list[Action]:
        self.blacklist[neighbour] = now + self.params.blacklist_timeout_s
        self.stats["blacklisted"] += 1
        return []

    # ================================================================== Hellos (§6.9)
    def _hello_timer(self, now: float) -> list[Action]:
        p = self.params
        if self._hello_after_rreq:
            return self._hello_timer_after_rreq(now)
        actions: list[Action] = [SetTimer(("hello",), now + p.hello_interval_s)]
        if self.waiting_after_reboot(now):
            return actions
        if p.hello_mode == "active-routes" and not self.routes.any_active(now):
            return actions
        if p.hello_suppressed_by_broadcast and now - self._last_broadcast_s < p.hello_interval_s:
            return actions  # a recent broadcast already told the neighbours we are here
        actions.append(self._hello_action(now))
        return actions

    def _hello_action(self, now: float) -> SendControl:
        """The Hello to broadcast now (§6.9), counted."""
        hello = make_hello(
            self.address, self.seq, self._hello_lifetime_ms, self.hello_extensions(now)
        )
        self.stats["hello_sent"] += 1
        self._last_broadcast_s = now
        return SendControl(encode(hello), BROADCAST, 1)

    def _hello_timer_after_rreq(self, now: float) -> list[Action]:
        """``hello_deferral = "after-rreq"`` (ns-3 3.44's ``HelloTimerExpire``): an RREQ
        sent since the previous expiry cancels this Hello and moves the next expiry to
        HELLO_INTERVAL after that RREQ; otherwise a Hello goes out and the next expiry is
        HELLO_INTERVAL later."""
        p = self.params
        previous, self._hello_fired_s = self._hello_fired_s, now
        if self._last_rreq_s > previous:
            return [SetTimer(("hello",), max(now, self._last_rreq_s + p.hello_interval_s))]
        actions: list[Action] = [SetTimer(("hello",), now + p.hello_interval_s)]
        if self.waiting_after_reboot(now):
            return actions
        if p.hello_mode == "active-routes" and not self.routes.any_active(now):
            return actions
        actions.append(self._hello_action(now))
        return actions

    def _recv_hello(self, now: float, hello: Rrep, sender: int) -> list[Action]:
        self.stats["hello_received"] += 1
        default_s = self._hello_lifetime_s
        lifetime_s = hello.lifetime_ms / 1000.0 if hello.lifetime_ms else default_s
        # ns-3's ProcessHello lists the neighbour (then the table's hello() below knows it)
        actions = self._ns3_list(sender, now, default_s) if self._ns3_neighbours else []
        # any packet refreshes a known neighbour for the default Hello lifetime, the Hello
        # for its own (NeighbourTable.hello makes that one update)
        if self.neighbour_table.hello(sender, now, lifetime_s, default_s):
            table = self.neighbour_table
            expires_s = table.expires_at(sender)
            assert expires_s is not None  # heard just now
            actions.append(
                SetTimer(("neighbour", sender), expires_s, partial(table.expires_at, sender))
            )
        routes = self.routes
        entry = routes.get(sender, now)
        until = now + lifetime_s
        if entry is None:
            routes.put(RouteEntry(sender, hello.dest_seq, True, ROUTE_VALID, 1, sender, until))
        else:
            # §6.9: an active route to the neighbour, which "MUST subsequently contain the
            # latest Destination Sequence Number from the Hello message" (even a lower one).
            old_life_s = entry.lifetime_s
            usable = entry.state is ROUTE_VALID and old_life_s >= now  # is_valid
            entry.dest_seq, entry.valid_seq = hello.dest_seq, True
            entry.state, entry.hop_count = ROUTE_VALID, 1
            if entry.next_hop != sender:  # (set_next_hop's own test, without the call)
                routes.set_next_hop(entry, sender)
            # ns-3's ProcessHello: max, always; max(old, until) written out, no call
            if until > old_life_s or not (usable or self._ns3_neighbour_routes):
                entry.lifetime_s = until
        if sender in self.discoveries or sender in self._buffer:  # (_route_available's test)
            actions += self._route_available(now, sender)
        more = self.on_hello(now, sender, hello)
        if more:
            actions += more
        return actions

    def _neighbour_timer(self, now: float, neighbour: int, key: Hashable) -> list[Action]:
        table = self.neighbour_table
        expires = table.expires_at(neighbour)
        if expires is None:
            return []
        if expires > now:  # heard again meanwhile: check again at the new expiry
            # (the same key, ("neighbour", neighbour); SetTimer.due's promise is this line)
            return [SetTimer(key, expires, partial(table.expires_at, neighbour))]
        self.stats["neighbours_lost"] += 1
        return self._lose_neighbour(now, neighbour)

    # ================================================================== ns-3's neighbour list
    def _ns3_list(self, neighbour: int, now: float, lifetime_s: float) -> list[Action]:
        """List ``neighbour`` until at least ``now + lifetime_s`` (ns-3's
        ``Neighbors::Update``: the later of the two expiries, an expired entry not yet
        purged revived); a new entry makes ns-3 purge the list (:meth:`_ns3_purge`)."""
        table = self.neighbour_table
        new = neighbour not in table
        table.heard(neighbour, now, lifetime_s)
        return self._ns3_purge(now) if new else []

    def _ns3_list_unicast_sender(self, now: float, event: ControlReceived) -> list[Action]:
        """ns-3 3.44's ``RouteInput`` for a unicast datagram delivered to this node: with a
        valid route to the datagram's IP source it lists that route's next hop for
        ACTIVE_ROUTE_TIMEOUT (``m_nb.Update``), before the AODV socket gets the message
        (``RecvAodv``, then ``UpdateRouteToNeighbor``: the route is looked up as it was
        before this message). AODV's own unicast messages take this path, and for them the
        IP source is the neighbour that sent them: every RREP that is not a Hello
        (forwarded, intermediate, gratuitous) and every RREP-ACK, which AODV always sends
        unicast, and a RERR when it came unicast (``event.unicast``: ns-3 unicasts a RERR
        to a single precursor or to the next hop towards a data packet's source, and
        broadcasts it otherwise; a broadcast takes ``RouteInput``'s broadcast branch, which
        lists nobody)."""
        msg = hear_shared(event.payload).message
        if type(msg) is Rrep:
            if is_hello(msg, event.sender):
                return []
        elif type(msg) is Rerr:
            if not event.unicast:
                return []
        elif type(msg) is not RrepAck:
            return []
        back = self.routes.valid(event.sender, now)
        if back is None:
            return []
        return self._ns3_list(back.next_hop, now, self._art)

    def _ns3_purge(self, now: float) -> list[Action]:
        """ns-3's ``Neighbors::Purge``: every expired entry is a link break (its
        link-failure callback, ``SendRerrWhenBreaksLinkToNextHop``); then the purge timer
        restarts, HELLO_INTERVAL from now (ns-3 makes the timer with the Hello interval).
        Purges come from that timer, a new entry and a MAC failure only, so an entry can
        outlive its expiry by up to HELLO_INTERVAL, and a route learnt through the
        neighbour meanwhile still ends at the purge. An empty list stops the timer."""
        table = self.neighbour_table
        assert isinstance(table, Ns3NeighbourList)  # link_failure_scope = "neighbour-list"
        if not table:
            return []
        actions: list[Action] = []
        for neighbour in table.expired(now):
            actions += self._lose_neighbour(now, neighbour)
        actions.append(SetTimer(("ns3_purge",), now + self.params.hello_interval_s))
        return actions

    def _ns3_list_forwarding(self, now: float, packet: DataPacket, next_hop: int) -> list[Action]:
        """ns-3's ``Forwarding`` lists the next hop and the next hop of the route to the
        packet's source (whatever that route's state) for ACTIVE_ROUTE_TIMEOUT."""
        actions = self._ns3_list(next_hop, now, self._art)
        back = self.routes.get(packet.src, now)
        if back is not None:
            actions += self._ns3_list(back.next_hop, now, self._art)
        return actions

    def _listed_link_failure(self, now: float, event: LinkFailure) -> list[Action]:
        """``link_failure_scope = "neighbour-list"``: the MAC gave up on a frame to
        ``event.next_hop``. As ns-3's ``Neighbors::ProcessTxError``, only a listed
        neighbour is lost (§6.11 case i for its routes); the failed packet is dropped either
        way, and a failed RREP blacklists nobody (ns-3 blacklists only on a missing
        RREP-ACK)."""
        actions: list[Action] = []
        if event.next_hop in self.neighbour_table:  # expired or not, until purged
            actions += self._lose_neighbour(now, event.next_hop)
        actions += self._ns3_purge(now)  # ProcessTxError always purges
        if event.packet is not None:
            actions.append(Drop(event.packet, DropReason.LINK_BREAK))
        return actions

    # ================================================================== link breaks, RERR
    def _lose_neighbour(
        self, now: float, neighbour: int, repair_dest: int | None = None
    ) -> list[Action]:
        """The link to ``neighbour`` is gone: forget it (also as a precursor), invalidate
        the routes through it and tell their precursors (§6.11 case i), except for
        ``repair_dest``, which the caller repairs locally (§6.12)."""
        known = neighbour in self.neighbour_table
        self.neighbour_table.remove(neighbour)
        actions = self.on_neighbour_lost(now, neighbour)
        if known:
            actions.append(CancelTimer(("neighbour", neighbour)))
        if self._ns3_rerr:
            return actions + self._ns3_break_link(now, neighbour)
        broken = self.routes.lose_neighbour(neighbour, now)  # precursors dropped too
        for entry in broken:
            if entry.valid_seq and self._break_bumps_seq:
                entry.dest_seq = seq_increment(entry.dest_seq)
            entry.state = RouteState.INVALID
            entry.lifetime_s = now + self._delete_period_s
        report = [e for e in broken if e.dest != repair_dest and e.precursors]
        if report and self.report_link_break(now, neighbour):
            actions += self._rerr_for_entries(now, report)
        return actions

    def _recv_rerr(self, now: float, rerr: Rerr, sender: int) -> list[Action]:
        self.stats["rerr_received"] += 1
        actions = self.on_rerr(now, rerr, sender)
        if self._ns3_rerr:
            return actions + self._ns3_recv_rerr(now, rerr, sender)
        affected: list[RouteEntry] = []
        for dest, seq in rerr.unreachable:
            entry = self.routes.valid(dest, now)
            if entry is None or entry.next_hop != sender:
                continue
            affected.append(entry)
            if rerr.no_delete:  # §6.12: a repair downstream; the route MUST NOT be deleted
                continue
            # §6.11 (iii): the number is copied from the RERR, unless that would make it
            # older (§6.1: stale information MUST be discarded)
            if self._break_bumps_seq:
                entry.dest_seq = seq_max(entry.dest_seq, seq) if entry.valid_seq else seq
                entry.valid_seq = True
            entry.state = RouteState.INVALID
            entry.lifetime_s = now + self._delete_period_s
        report = [e for e in affected if e.precursors - {sender}]
        if report and not self.waiting_after_reboot(now):  # §6.13: forward no control
            actions += self._rerr_for_entries(now, report, rerr.no_delete, sender)
        return actions

    def _rerr_for_entries(
        self,
        now: float,
        entries: list[RouteEntry],
        no_delete: bool = False,
        exclude: int | None = None,
    ) -> list[Action]:
        """One RERR listing ``entries`` (their destinations and current sequence numbers)
        to the union of their precursors. The precursor lists are cleared once the RERR
        is sent (not when the rate limit suppresses it), except with the N flag, whose
        routes stay in use."""
        notify: set[int] = set().union(*(e.precursors for e in entries))
        if exclude is not None:
            notify.discard(exclude)
        if not notify:
            return []
        if self._control_via_route and len(notify) == 1:
            return self._rerr_to_one_precursor(now, entries, notify, no_delete)
        actions = self._send_rerr(now, [(e.dest, e.dest_seq) for e in entries], notify, no_delete)
        if actions and not no_delete:
            for e in entries:
                self.routes.clear_precursors(e)
        return actions

    def _rerr_to_one_precursor(
        self, now: float, entries: list[RouteEntry], notify: set[int], no_delete: bool
    ) -> list[Action]:
        """``control_unicast = "via-route"``: a RERR of case (i) or (iii) for a single
        precursor, as ns-3 3.44's ``SendRerrMessage`` sends it: nothing at all when there
        is no valid route to the precursor now; else the RERR leaves after a jitter and
        goes through ``RouteOutput`` then, so a route to the precursor invalidated in
        between (typically by the same ``Neighbors::Purge``, which closes every expired
        neighbour at once) makes it wait for a discovery of the precursor. Here the route
        is looked up again at the end of the current event (:meth:`_rerr_timer`), as the
        router draws no jitter of its own."""
        (neighbour,) = notify
        if self.routes.valid(neighbour, now) is None:
            return []
        if not self._rerr_allowed(now):  # as in _send_rerr
            self.stats["rerr_rate_limited"] += 1
            return []
        self._rerr_times.append(now)
        unreachable = [(e.dest, e.dest_seq) for e in entries]
        later = self._rerr_later.setdefault(neighbour, [])
        for start in range(0, len(unreachable), 255):
            later.append(encode(Rerr(tuple(unreachable[start : start + 255]), no_delete)))
            self.stats["rerr_sent"] += 1
        if not no_delete:
            for e in entries:
                self.routes.clear_precursors(e)
        return [SetTimer(("rerr_later", neighbour), now)]

    def _rerr_timer(self, now: float, neighbour: int) -> list[Action]:
        actions: list[Action] = []
        for payload in self._rerr_later.pop(neighbour, ()):
            actions += self._unicast_via_route(now, payload, neighbour, 1)
        return actions

    # ================================================================== ns-3's RERRs
    def _ns3_break_link(self, now: float, neighbour: int) -> list[Action]:
        """``rerr_scope = "every-entry"``: ns-3 3.44's ``SendRerrWhenBreaksLinkToNextHop``.
        Nothing at all without an entry for ``neighbour``; else one RERR for that entry and
        every entry through ``neighbour`` still in the table, valid or not, to the union of
        their precursors (:meth:`_ns3_send_rerr`), sent before the valid ones among them are
        invalidated (``InvalidateRoutesWithDst``). No precursor list changes (local repair
        is not modelled here: ns-3 has none)."""
        own = self.routes.get(neighbour, now)
        if own is None:
            return []
        entries = self.routes.live_via(neighbour, now)
        if own.next_hop != neighbour:  # (a route to it through another node: listed too)
            entries = sorted([own, *entries], key=_entry_dest)
        actions: list[Action] = []
        if self.report_link_break(now, neighbour):
            actions = self._ns3_send_rerr(now, entries)
        for entry in entries:
            if entry.state is ROUTE_VALID:
                if entry.valid_seq and self._break_bumps_seq:
                    entry.dest_seq = seq_increment(entry.dest_seq)
                entry.state = RouteState.INVALID
                entry.lifetime_s = now + self._delete_period_s
        return actions

    def _ns3_recv_rerr(self, now: float, rerr: Rerr, sender: int) -> list[Action]:
        """``rerr_scope = "every-entry"``: ns-3 3.44's ``RecvError``: the RERR's
        destinations that have an entry through ``sender`` (valid or not) are reported on
        (:meth:`_ns3_send_rerr`, the sender not excluded), then the valid ones invalidated."""
        seqs = dict(rerr.unreachable)
        entries = [e for e in self.routes.live_via(sender, now) if e.dest in seqs]
        actions: list[Action] = []
        if entries and not self.waiting_after_reboot(now):  # §6.13: forward no control
            actions = self._ns3_send_rerr(now, entries)
        for entry in entries:
            if entry.state is ROUTE_VALID:
                if self._break_bumps_seq:  # §6.11 (iii), as the RFC path
                    seq = seqs[entry.dest]
                    entry.dest_seq = seq_max(entry.dest_seq, seq) if entry.valid_seq else seq
                    entry.valid_seq = True
                entry.state = RouteState.INVALID
                entry.lifetime_s = now + self._delete_period_s
        return actions

    def _ns3_send_rerr(self, now: float, entries: list[RouteEntry]) -> list[Action]:
        """ns-3 3.44's ``SendRerrMessage`` for a RERR listing ``entries`` to the union of
        their precursors: nothing without precursors or past RERR_RATELIMIT; to a single
        precursor only with a valid route to it (then as :meth:`_rerr_to_one_precursor`
        with ``control_unicast = "via-route"``), counted against the limit; to several,
        broadcast when at least one has a valid route, not counted. Precursor lists are
        kept."""
        precursors: set[int] = set().union(*(e.precursors for e in entries))
        if not precursors:
            return []
        if not self._rerr_allowed(now):
            self.stats["rerr_rate_limited"] += 1
            return []
        unreachable = [(e.dest, e.dest_seq) for e in entries]
        payloads = [
            encode(Rerr(tuple(unreachable[start : start + 255])))
            for start in range(0, len(unreachable), 255)
        ]
        routes = self.routes
        if len(precursors) == 1:
            (neighbour,) = precursors
            if routes.valid(neighbour, now) is None:
                return []
            self._rerr_times.append(now)
            self.stats["rerr_sent"] += len(payloads)
            if self._control_via_route:
                self._rerr_later.setdefault(neighbour, []).extend(payloads)
                return [SetTimer(("rerr_later", neighbour), now)]
            return [SendControl(payload, neighbour, 1, jitter=False) for payload in payloads]
        if all(routes.valid(n, now) is None for n in precursors):
            return []
        self.stats["rerr_sent"] += len(payloads)
        self._last_broadcast_s = now
        return [SendControl(payload, BROADCAST, 1) for payload in payloads]

    def _ns3_rerr_no_route(self, now: float, packet: DataPacket, seq: int) -> list[Action]:
        """ns-3 3.44's ``SendRerrWhenNoRouteToForward`` (the caller checked the rate
        limit, which it does not count): a RERR for the packet's destination to the next
        hop of the valid route back to the packet's source, else broadcast, at once."""
        payload = encode(Rerr(((packet.dst, seq),)))
        self.stats["rerr_sent"] += 1
        back = self.routes.valid(packet.src, now)
        if back is None:
            self._last_broadcast_s = now
            return [SendControl(payload, BROADCAST, 1, jitter=False)]
        if self._control_via_route:
            return self._unicast_via_route(now, payload, back.next_hop, 1)
        return [SendControl(payload, back.next_hop, 1, jitter=False)]

    def _rerr_allowed(self, now: float) -> bool:
        """Whether RERR_RATELIMIT leaves room for one more RERR at ``now`` (§6.11)."""
        times = self._rerr_times
        while times and times[0] <= now - 1.0:
            times.popleft()
        return len(times) < self.params.rerr_ratelimit

    def _send_rerr(
        self,
        now: float,
        unreachable: list[tuple[int, int]],
        notify: set[int],
        no_delete: bool = False,
    ) -> list[Action]:
        """Send a RERR listing ``unreachable`` to the neighbours in ``notify``: unicast
        to a single one, else (several, or none named) broadcast with TTL 1 (§6.11).
        Rate-limited (§6.11): returns no action when the limit suppresses it."""
        if not self._rerr_allowed(now):
            self.stats["rerr_rate_limited"] += 1
            return []
        self._rerr_times.append(now)
        actions: list[Action] = []
        for start in range(0, len(unreachable), 255):
            payload = encode(Rerr(tuple(unreachable[start : start + 255]), no_delete))
            self.stats["rerr_sent"] += 1
            if len(notify) == 1 and self._control_via_route:
                actions += self._unicast_via_route(now, payload, next(iter(notify)), 1)
            elif len(notify) == 1:
                actions.append(SendControl(payload, next(iter(notify)), 1, jitter=False))
            else:
                self._last_broadcast_s = now
                actions.append(SendControl(payload, BROADCAST, 1))
        return actions

    # ================================================================== routes and buffer
    def _touch_neighbour_route(self, now: float, neighbour: int) -> None:
        """§6.5/§6.7: create or refresh a route to the previous hop, without a valid
        sequence number (lifetime ACTIVE_ROUTE_TIMEOUT)."""
        until = now + self._art
        entry = self.routes.get(neighbour, now)
        if entry is None:
            self.routes.put(RouteEntry(neighbour, 0, False, ROUTE_VALID, 1, neighbour, until))
        elif (
            entry.next_hop == neighbour
            and entry.hop_count == 1
            and entry.state is ROUTE_VALID  # entry.is_valid(now), inlined (every RREQ copy)
            and entry.lifetime_s >= now
        ):
            if until > entry.lifetime_s:  # max(entry.lifetime_s, until)
                entry.lifetime_s = until
        else:
            # A lost or multi-hop route becomes the direct link, and its sequence number is
            # no longer vouched for (it may be one we incremented ourselves at a break), so
            # this node will not answer RREQs for the neighbour from it (as ns-3 does).
            entry.state, entry.hop_count = ROUTE_VALID, 1
            self.routes.set_next_hop(entry, neighbour)
            entry.valid_seq = False
            entry.lifetime_s = until

    def _ns3_update_route_to_neighbour(self, now: float, neighbour: int) -> None:
        """``neighbour_route_update = "every-message"``: ns-3 3.44's
        ``RoutingProtocol::UpdateRouteToNeighbor``, run for every AODV message heard. A
        one-hop entry with a valid sequence number only has its lifetime raised to
        ACTIVE_ROUTE_TIMEOUT and keeps its state (an invalid one stays invalid); no
        entry, or any other, becomes a valid one-hop route without a valid sequence
        number for at least ACTIVE_ROUTE_TIMEOUT."""
        until = now + self._art
        entry = self.routes.get(neighbour, now)
        if entry is None:
            self.routes.put(RouteEntry(neighbour, 0, False, ROUTE_VALID, 1, neighbour, until))
        elif entry.valid_seq and entry.hop_count == 1:
            entry.lifetime_s = max(entry.lifetime_s, until)
        else:
            entry.state, entry.hop_count = ROUTE_VALID, 1
            self.routes.set_next_hop(entry, neighbour)
            entry.valid_seq = False
            entry.lifetime_s = max(entry.lifetime_s, until)
            if self._ns3_rerr:  # ns-3 rebuilds this entry: no precursors
                self.routes.clear_precursors(entry)

    def _ns3_first_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        """A first RREQ with ``neighbour_route_update = "every-message"``. ns-3 3.44's
        ``RecvRequest`` updates the reverse route, then makes the sender's entry a valid
        one-hop route without a valid sequence number and a lifetime of exactly
        ACTIVE_ROUTE_TIMEOUT, then answers or forwards. Here the sender's entry is set
        first (the answer goes to the sender) and again after the reverse route when the
        sender is the originator, so that the entry ends as ns-3 leaves it."""
        self._ns3_neighbour_from_rreq(now, sender)
        actions: list[Action] = []
        if self._ns3_neighbours:  # ns-3's RecvRequest lists the sender of a first RREQ
            actions = self._ns3_list(sender, now, self._hello_lifetime_s)
        actions += self.on_first_rreq(now, rreq, sender, ttl)
        if rreq.orig == sender:
            self._ns3_neighbour_from_rreq(now, sender)
        return actions

    def _ns3_neighbour_from_rreq(self, now: float, neighbour: int) -> None:
        entry = self.routes.get(neighbour, now)
        if entry is not None:  # made by _ns3_update_route_to_neighbour for this message
            entry.state, entry.hop_count = ROUTE_VALID, 1
            self.routes.set_next_hop(entry, neighbour)
            entry.valid_seq = False
            entry.lifetime_s = now + self._art

    def _route_available(self, now: float, dest: int) -> list[Action]:
        """A valid route to ``dest`` may exist now: end its discovery, send its buffer."""
        if dest not in self.discoveries and dest not in self._buffer:
            return []
        entry = self.routes.valid(dest, now)
        if entry is None:
            return []
        actions: list[Action] = []
        disc = self.discoveries.pop(dest, None)
        if disc is not None:
            actions.append(CancelTimer(("discovery", dest)))
            if disc.repair_hops is not None and entry.hop_count > disc.repair_hops:
                # §6.12: a longer repaired route: tell the precursors (N: keep the route)
                actions += self._rerr_for_entries(now, [entry], no_delete=True)
        queue = self._buffer.pop(dest, None)
        if queue:
            actions.append(CancelTimer(("buffer", dest)))
            self._buffered -= len(queue)
            for packet, _, came_from in queue:
                actions += self.send_data(now, packet, entry.next_hop, came_from)
        waiting = self._control_waiting.pop(dest, None) if self._control_waiting else None
        if waiting:  # control_unicast = "via-route": messages that waited for this route
            actions += [SendControl(payload, dest, ttl, jitter=False) for payload, ttl in waiting]
        return actions

    def _unicast_via_route(
        self, now: float, payload: bytes, neighbour: int, hops: int
    ) -> list[Action]:
        """``control_unicast = "via-route"`` (ns-3's ``RouteOutput`` for AODV's own
        unicasts): send to ``neighbour`` if a valid route to it exists, else keep the
        message and discover a route to the neighbour."""
        ttl = max(1, min(hops, 255))
        if self.routes.valid(neighbour, now) is not None:
            return [SendControl(payload, neighbour, ttl, jitter=False)]
        self._control_waiting.setdefault(neighbour, []).append((payload, ttl))
        return self.start_discovery(now, neighbour)

    def _flush_buffer(self, now: float, dest: int, reason: DropReason) -> list[Action]:
        queue = self._buffer.pop(dest, None)
        if not queue:
            return []
        self._buffered -= len(queue)
        drops: list[Action] = [Drop(packet, reason) for packet, _, _ in queue]
        return [CancelTimer(("buffer", dest)), *drops]

    def _buffer_timer(self, now: float, dest: int) -> list[Action]:
        queue = self._buffer.get(dest)
        if not queue:
            return []
        actions: list[Action] = []
        while queue and queue[0][1] <= now:
            packet, _, _ = queue.popleft()
            self._buffered -= 1
            actions.append(Drop(packet, DropReason.BUFFER_TIMEOUT))
        if queue:
            actions.append(SetTimer(("buffer", dest), queue[0][1]))
        else:
            del self._buffer[dest]
        return actions

    def buffered(self, dest: int | None = None) -> int:
        """How many data packets wait for a discovery (for ``dest``, or in total)."""
        if dest is None:
            return self._buffered
        return len(self._buffer.get(dest, ()))


#: frac(golden ratio): consecutive addresses spread evenly over [0, 1) (hello_start_spread_s)
_GOLDEN_FRACTION = 0.6180339887498949


def _rrep_from_route(now: float, route: RouteEntry, dest: int, orig: int) -> Rrep:
    """An RREP for ``dest`` answered from this node's ``route`` to it (§6.6.2, §6.6.3): its
    sequence number, hop count and remaining lifetime."""
    return Rrep(
        dest=dest,
        dest_seq=route.dest_seq,
        orig=orig,
        lifetime_ms=max(0, round((route.lifetime_s - now) * 1000)),
        hop_count=route.hop_count,
    )


def _confirms(entry: RouteEntry | None, seq: int, hop_count: int, sender: int, now: float) -> bool:
    """Whether ``entry`` is already the route an RREP from ``sender`` offers: valid, via
    ``sender``, the same valid sequence number and no more hops."""
    return (
        entry is not None
        and entry.is_valid(now)
        and entry.next_hop == sender
        and entry.valid_seq
        and seq_diff(seq, entry.dest_seq) == 0
        and entry.hop_count <= hop_count
    )


class Ns3NeighbourList(NeighbourTable):
    """ns-3 3.44's AODV neighbour list (``aodv-neighbor.cc``, ``Neighbors``), used with
    ``link_failure_scope = "neighbour-list"``: entries are made and extended only where ns-3
    calls ``Neighbors::Update`` (a Hello, a first RREQ, data forwarded or delivered; the
    router calls :meth:`heard` there); other packets from a listed neighbour (RREPs,
    RERRs, duplicate RREQs, data) do not extend it, unlike §6.9's table."""

    __slots__ = ()

    def refresh(self, neighbour: int, now: float, lifetime_s: float) -> bool:
        """Whether ``neighbour`` is listed; its entry is left as it is."""
        return neighbour in self

    def expired(self, now: float) -> list[int]:
        """The listed neighbours whose entry expired before ``now``, in listing order."""
        return [n for n, until in self._expires.items() if until < now]

    def __len__(self) -> int:
        return len(self._expires)
