"""AODV parameters: RFC 3561 §10 defaults and the RFC's formulas for derived values.

Times are in seconds (the RFC states them in milliseconds). One frozen, validated object
holds every constant so that a run's configuration is data (``[protocol.params]`` in a
TOML file maps onto these field names).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from ugvnet.config_io import StrictModel

HelloMode = Literal["active-routes", "all", "off"]
SeqOnBreak = Literal["rfc", "unchanged"]
RrepForwarding = Literal["rfc", "every"]
LinkFailureScope = Literal["any", "neighbour-list"]
HelloDeferral = Literal["rfc", "after-rreq"]
ControlUnicast = Literal["direct", "via-route"]
NeighbourRouteUpdate = Literal["rfc", "every-message"]
RerrScope = Literal["rfc", "every-entry"]

#: The ``AodvParams`` fields and values that reproduce ns-3 3.44's departures from RFC 3561
#: (docs/ns3-validation.md, "Packet by packet", items 2, 3, 6, 7, 8, 10, 12 and 16); the
#: defaults stay the RFC's. ``benchmarks/validate_ns3.py --ns3-aodv`` and the fuzz targets
#: use them.
NS3_AODV_SWITCHES: dict[str, str | float] = {
    "seq_on_break": "unchanged",
    "rrep_forwarding": "every",
    "link_failure_scope": "neighbour-list",
    "hello_deferral": "after-rreq",
    "hello_start_spread_s": 0.1,
    "control_unicast": "via-route",
    "neighbour_route_update": "every-message",
    "rrep_ack_for_neighbour": True,
    "rrep_via_invalid_reverse_route": True,
    "rerr_scope": "every-entry",
}


class AodvParams(StrictModel):
    """RFC 3561 §10 configuration parameters plus the few choices the RFC leaves open.

    Derived values (``net_traversal_time_s``, ``path_discovery_time_s``, ...) are
    properties computed by the RFC's formulas from the fields, so they cannot drift.

    Choices beyond the RFC's table:

    ``hello_mode``
        ``"active-routes"``: a node broadcasts Hellos only while it is part of an active
        route (§6.9, "a node SHOULD only use hello messages if it is part of an active
        route"); ``"all"``: every node broadcasts Hellos all the time (ns-3's default);
        ``"off"``: no Hellos, link breaks come only from link-layer feedback.
    ``hello_suppressed_by_broadcast``
        §6.9: a Hello is due only if the node has not broadcast anything (an RREQ, a RERR)
        in the last HELLO_INTERVAL. Set False to send a Hello every interval regardless
        (contact-time counting in AODV-LocPred wants one Hello per interval).
    ``buffer_packets`` / ``buffer_timeout_s``
        Data packets waiting for a route discovery, per node (ns-3: 64 packets, 30 s).
    ``gratuitous_rrep``
        Set the G flag on RREQs we originate (§6.6.3; ns-3's default is on).
    ``destination_only``
        Set the D flag on RREQs we originate (only the destination may answer).
    ``rrep_ack_required``
        Set the A flag on every RREP we send or forward and blacklist the next hop when no
        RREP-ACK comes back within NEXT_HOP_WAIT (§6.8). Off by default: with link-layer
        feedback a failed RREP transmission already blacklists the next hop.
    ``seq_on_break``
        ``"rfc"`` (default): §6.11 rule 1, a route invalidated by a detected link break
        (cases i and ii) gets its destination sequence number incremented, and one
        invalidated by a RERR (case iii) takes the RERR's number, so that the next RREQ asks
        for a route fresher than the broken one. ``"unchanged"``: the number stays as it
        was in both cases, as in ns-3 3.44's AODV (``RoutingTableEntry::Invalidate`` and
        ``RecvError``); then every RREQ for a destination asks for the number it already
        announced and any node with a valid route answers it (docs/ns3-validation.md).
        Only for comparisons with ns-3.
    ``rrep_forwarding``
        ``"rfc"`` (default): §6.7, an intermediate node forwards an RREP only when it
        created or updated its route to the RREP's destination (or the RREP confirms the
        route it holds). ``"every"``: it forwards every RREP it has a valid reverse route
        for, as ns-3 3.44's ``RecvReply`` does, also those that changed nothing (a second
        reply with the same sequence number and more hops). Only for comparisons with ns-3.
    ``link_failure_scope``
        ``"any"`` (default): every link-layer failure (``LinkFailure``, the MAC gave up
        after its retries) is a link break (§6.11 case i): the routes through that next hop
        are invalidated and the packet that failed is rerouted or buffered.
        ``"neighbour-list"``: as ns-3 3.44's AODV, a failure breaks the link only when the
        next hop is in a neighbour list kept as ns-3 keeps its ``Neighbors`` (3.44's
        ``aodv-neighbor.cc``, ``Neighbors::ProcessTxError`` closes only a listed neighbour
        whose MAC address matches the frame's receiver): an entry is made or extended by
        a Hello (``ProcessHello``, ALLOWED_HELLO_LOSS * HELLO_INTERVAL), by a first RREQ
        from that neighbour (``RecvRequest``, the same lifetime), and for
        ACTIVE_ROUTE_TIMEOUT by data this node forwards (``Forwarding``: the next hop and
        the next hop towards the source) and by every unicast datagram delivered to this
        node (``RouteInput``: the next hop of the valid route to the datagram's source,
        looked up before the message is processed): data for this node (the next hop
        towards its source) and AODV's own unicast messages, RREPs and RREP-ACKs (the
        neighbour that sent them; unicast RERRs too in ns-3, but a received RERR does not
        say whether it was unicast, so here they list nobody); not by data this node
        originates (``RouteOutput`` refreshes only the routes), broadcast RERRs or
        duplicate RREQs. This list replaces §6.9's neighbour table. Expired entries become
        link breaks only when the list is purged (``Neighbors::Purge``: on a timer of
        HELLO_INTERVAL restarted by each purge, on a new entry, on a MAC failure), so a
        route learnt through a neighbour shortly after its entry expired still ends at the
        purge. A failure
        towards an unlisted next hop changes nothing, so a source's route through a next
        hop that left and was purged stays in use, kept alive by the data it loses. Either
        way the packet that failed is dropped (``link_break``): ns-3's MAC drops the MPDU
        and AODV never sees it again; a failed RREP blacklists nobody. Only for
        comparisons with ns-3 (docs/ns3-validation.md).
    ``hello_deferral``
        How a broadcast defers the next Hello (with ``hello_suppressed_by_broadcast``).
        ``"rfc"`` (default): §6.9, every HELLO_INTERVAL the node checks whether it
        broadcast anything (RREQ, RERR, Hello) in the last HELLO_INTERVAL and sends a Hello
        only if not. ``"after-rreq"``: as ns-3 3.44's ``RoutingProtocol::HelloTimerExpire``:
        only RREQs (originated or forwarded; ns-3 sets ``m_lastBcastTime`` in
        ``SendRequest`` and ``RecvRequest`` only) count; a timer expiry that finds an RREQ
        sent since the previous expiry sends no Hello and fires again HELLO_INTERVAL after
        that RREQ, so the window checked is shorter than HELLO_INTERVAL and more Hellos go
        out. Only for comparisons with ns-3.
    ``hello_start_spread_s``
        The first Hello timer expiry of node ``i`` is at ``frac(i * 0.618...) *
        hello_start_spread_s`` after the router starts (0 s by default: every node's
        Hellos fall due together, each then delayed by the driver's broadcast jitter).
        ns-3 3.44's ``RoutingProtocol::DoInitialize`` starts each node's Hello timer at a
        random whole number of milliseconds in 0..100: 0.1 reproduces that spread. The
        router draws no random numbers, so the offsets are a fixed low-discrepancy
        sequence over the addresses, not draws.
    ``control_unicast``
        ``"direct"`` (default): an RREP or a RERR for a single precursor goes to that
        neighbour directly (§6.6, §6.7, §6.11). ``"via-route"``: as ns-3 3.44, whose AODV
        sends them through a UDP socket, so that ``RoutingProtocol::RouteOutput`` needs a
        valid route entry for the neighbour's address: without one the message waits
        (``DeferredRouteOutput``) and a route discovery for the neighbour starts
        (``SendRequest``); it goes out when a route appears and is dropped if the
        discovery fails. (ns-3 then sends it along that route; ugvnet sends it to the
        neighbour.) RREP-ACKs (§6.8) likewise; with ``neighbour_route_update = "rfc"``
        the RREP they answer has just made the route to their receiver valid, so they go
        at once. A RERR of §6.11 case (i) or (iii) for a single precursor follows ns-3's
        ``SendRerrMessage``: not sent at all without a valid route to the precursor, else
        its route is looked up again when it leaves (ns-3: after a 0..10 ms jitter; here
        at the end of the event), and it waits if the route has gone meanwhile. Only for
        comparisons with ns-3.
    ``neighbour_route_update``
        How a message from a neighbour updates the route entry for that neighbour.
        ``"rfc"`` (default): an RREQ (§6.5) or RREP (§6.7) from it creates or refreshes a
        valid one-hop route without a valid sequence number, revalidating a lost one;
        Hellos as §6.9. ``"every-message"``: as ns-3 3.44, where ``RecvAodv`` calls
        ``UpdateRouteToNeighbor`` for every AODV message (RREQ, duplicate or not, RREP,
        Hello, RERR, RREP-ACK): with no entry it makes a valid one-hop entry without a
        valid sequence number for ACTIVE_ROUTE_TIMEOUT; an entry that is one hop and has
        a valid sequence number (a Hello made it) only gets its lifetime raised to at
        least ACTIVE_ROUTE_TIMEOUT and keeps its state, so one that had expired or broken
        *stays invalid*; any other entry becomes a valid one-hop route without a valid
        sequence number, lifetime at least ACTIVE_ROUTE_TIMEOUT. Only a Hello
        (``ProcessHello``: valid, lifetime at least ALLOWED_HELLO_LOSS * HELLO_INTERVAL,
        also for an invalid entry), a first RREQ from the neighbour (``RecvRequest``:
        valid, no valid sequence number, lifetime exactly ACTIVE_ROUTE_TIMEOUT) and an
        RREP-ACK (``RecvReplyAck``: marked valid) revalidate it. With ``control_unicast =
        "via-route"`` an RREP, RERR or RREP-ACK for such a neighbour then waits for a
        route discovery for it: the trigger of most of ns-3's route discoveries by nodes
        that are not a flow's source (docs/ns3-validation.md, item 10). Only for
        comparisons with ns-3.
    ``rrep_ack_for_neighbour``
        Set the A flag on an intermediate node's RREP (§6.6.2) when the destination is
        one hop away, as ns-3 3.44's ``SendReplyByIntermediateNode`` does ("we are
        probably facing a unidirectional link"); the receiver answers with an RREP-ACK
        (§6.8). ns-3 prepares the RREP-ACK timer on a copy of the route entry and never
        starts it, so a missing RREP-ACK blacklists nobody here either (unlike
        ``rrep_ack_required``). Off by default. Only for comparisons with ns-3.
    ``rrep_via_invalid_reverse_route``
        Forward an RREP over a reverse route that exists but is invalid (expired or
        broken, not yet deleted), as ns-3 3.44's ``RecvReply``: it looks the route to the
        originator up with ``LookupRoute``, not ``LookupValidRoute``, drops the RREP only
        when there is no entry or the node is itself searching for the originator
        (``IN_SEARCH``), raises the entry's lifetime to at least ACTIVE_ROUTE_TIMEOUT and
        sends the RREP to its next hop, leaving the entry invalid. As there, a forwarded
        RREP leaves with the IP TTL it came with minus one and is dropped when that TTL
        was below 2 (without this bound RREPs circle over stale reverse routes); by
        default it leaves with the reverse route's hop count. RFC 3561 §6.7 forwards
        "using the reverse route", which must be valid; so does the default (False).
        With ``control_unicast = "via-route"`` such an RREP often waits for a discovery of
        its next hop (docs/ns3-validation.md, item 12). Only for comparisons with ns-3.
    ``rerr_scope``
        Which routes a RERR reports and to whom. ``"rfc"`` (default, §6.11): the *valid*
        routes through the broken next hop (or through the RERR's sender), to their
        precursors other than that sender; a precursor list is emptied once its RERR is
        sent, and a lost neighbour leaves every precursor list. ``"every-entry"``: as ns-3
        3.44's ``SendRerrWhenBreaksLinkToNextHop`` and ``RecvError``, which take every
        entry through that neighbour still in the table, valid or invalid
        (``RoutingTable::GetListOfDestinationWithNextHop``), with the neighbour's own entry
        on a link break (and send nothing, invalidating nothing, when it has none), to the
        union of their precursors, the RERR's sender not excluded; ns-3 never removes a
        precursor except by replacing the whole entry (an RREP that updates the route,
        ``UpdateRouteToNeighbor``'s rebuild), so lists outlive their RERRs and the
        neighbours in them. ``SendRerrMessage`` then unicasts to a single precursor with a
        valid route (else sends nothing), broadcasts to several when at least one has a
        valid route, and counts only the unicasts against RERR_RATELIMIT; a RERR for a
        data packet that cannot be forwarded (``SendRerrWhenNoRouteToForward``) goes to
        the next hop of the valid route back to the packet's source, else is broadcast,
        and is not counted either. ns-3 reads the RERR's N flag at another bit (the "Wire
        interop" section of docs/ns3-validation.md), so here N is not read. Only for
        comparisons with ns-3 (docs/ns3-validation.md, item 16).
    ``delete_period_k``
        K in DELETE_PERIOD = K * max(ACTIVE_ROUTE_TIMEOUT, HELLO_INTERVAL) (§10, K = 5).
    ``local_repair``
        Repair a link break locally (§6.12) when the destination is at most MAX_REPAIR_TTL
        hops away; off by default, as in ns-3. MIN_REPAIR_TTL is the last known hop count
        to the destination (§10 note), LOCAL_ADD_TTL is ``local_add_ttl``.

    §10 choices (docs/aodv.md, "Constants" has the reasons):

    ``ttl_start``
        None (default) resolves to 2 when every node sends Hellos (``hello_mode = "all"``)
        and 1 otherwise: the §10 note "TTL_START should be set to at least 2 if Hello
        messages are used" holds when Hellos already announce every neighbour; with Hellos
        only on active routes a TTL-1 ring still finds neighbours nobody announced.
    ``my_route_timeout_s``
        None (default) resolves to max(2 * ACTIVE_ROUTE_TIMEOUT, 2 * PATH_DISCOVERY_TIME)
        (11.2 s): the table's 2 * ACTIVE_ROUTE_TIMEOUT (6 s) breaks the §10 rule "MY_ROUTE_TIMEOUT
        MUST be at least 2 * PATH_DISCOVERY_TIME"; a value set explicitly must obey it.
    ``active_route_timeout_s``
        3 s, the table's value (and ns-3's), although §10 says it SHOULD be at least 10 s
        with link-layer breakage indications.
    """

    active_route_timeout_s: float = Field(3.0, gt=0, le=1e5)
    allowed_hello_loss: int = Field(2, ge=1, le=255)
    hello_interval_s: float = Field(1.0, ge=1e-2, le=3600.0)
    local_add_ttl: int = Field(2, ge=0, le=255)
    net_diameter: int = Field(35, ge=1, le=255)
    node_traversal_time_s: float = Field(0.040, ge=1e-4, le=10.0)
    rerr_ratelimit: int = Field(10, ge=1, le=1_000_000)
    rreq_retries: int = Field(2, ge=0, le=100)
    rreq_ratelimit: int = Field(10, ge=1, le=1_000_000)
    timeout_buffer: int = Field(2, ge=0, le=255)
    ttl_start: int | None = Field(None, ge=1, le=255)
    # a route lifetime goes into a 32-bit millisecond field: at most 4.29e6 s
    my_route_timeout_s: float | None = Field(None, gt=0, le=1e6)
    ttl_increment: int = Field(2, ge=1, le=255)
    ttl_threshold: int = Field(7, ge=1, le=255)
    delete_period_k: float = Field(5.0, gt=0, le=100.0)

    hello_mode: HelloMode = "active-routes"
    hello_suppressed_by_broadcast: bool = True
    buffer_packets: int = Field(64, ge=0, le=1_000_000)
    buffer_timeout_s: float = Field(30.0, gt=0, le=1e5)
    gratuitous_rrep: bool = True
    destination_only: bool = False
    rrep_ack_required: bool = False
    local_repair: bool = False
    seq_on_break: SeqOnBreak = "rfc"
    rrep_forwarding: RrepForwarding = "rfc"
    link_failure_scope: LinkFailureScope = "any"
    hello_deferral: HelloDeferral = "rfc"
    hello_start_spread_s: float = Field(0.0, ge=0.0, le=3600.0)
    control_unicast: ControlUnicast = "direct"
    neighbour_route_update: NeighbourRouteUpdate = "rfc"
    rrep_ack_for_neighbour: bool = False
    rrep_via_invalid_reverse_route: bool = False
    rerr_scope: RerrScope = "rfc"

    @model_validator(mode="after")
    def _consistent(self) -> AodvParams:
        # Resolve the None defaults once (the model is frozen, so they cannot drift later).
        if self.ttl_start is None:
            object.__setattr__(self, "ttl_start", 2 if self.hello_mode == "all" else 1)
        pdt2 = 2 * self.path_discovery_time_s
        if self.my_route_timeout_s is None:
            object.__setattr__(
                self, "my_route_timeout_s", max(2 * self.active_route_timeout_s, pdt2)
            )
        elif self.my_route_timeout_s < pdt2 - 1e-12:
            # §10: "The configured value for MY_ROUTE_TIMEOUT MUST be at least 2 *
            # PATH_DISCOVERY_TIME."
            raise ValueError(
                f"my_route_timeout_s ({self.my_route_timeout_s}) must be at least "
                f"2 * PATH_DISCOVERY_TIME ({pdt2:g} s with these parameters)"
            )
        if self.ttl_threshold < self.ttl_start:  # type: ignore[operator]
            raise ValueError(
                f"ttl_threshold ({self.ttl_threshold}) must be >= ttl_start ({self.ttl_start})"
            )
        if self.net_diameter < self.ttl_threshold:
            raise ValueError(
                f"net_diameter ({self.net_diameter}) must be >= ttl_threshold "
                f"({self.ttl_threshold})"
            )
        if self.hello_deferral != "rfc" and not self.hello_suppressed_by_broadcast:
            raise ValueError(
                f"hello_deferral {self.hello_deferral!r} needs hello_suppressed_by_broadcast "
                "(it says how a broadcast defers a Hello)"
            )
        if self.hello_start_spread_s > self.hello_interval_s:
            raise ValueError(
                f"hello_start_spread_s ({self.hello_start_spread_s}) must be at most "
                f"hello_interval_s ({self.hello_interval_s})"
            )
        if self.hello_mode != "off" and not (
            self.active_route_timeout_s > self.allowed_hello_loss * self.hello_interval_s
        ):
            # §10: "If Hello messages are used, then the ACTIVE_ROUTE_TIMEOUT parameter
            # value MUST be more than the value (ALLOWED_HELLO_LOSS * HELLO_INTERVAL)."
            raise ValueError(
                f"active_route_timeout_s ({self.active_route_timeout_s}) must exceed "
                f"allowed_hello_loss * hello_interval_s "
                f"({self.allowed_hello_loss * self.hello_interval_s}) when Hellos are used"
            )
        return self

    # ------------------------------------------------------------------ derived (§10)
    @property
    def net_traversal_time_s(self) -> float:
        """NET_TRAVERSAL_TIME = 2 * NODE_TRAVERSAL_TIME * NET_DIAMETER (2.8 s)."""
        return 2 * self.node_traversal_time_s * self.net_diameter

    @property
    def path_discovery_time_s(self) -> float:
        """PATH_DISCOVERY_TIME = 2 * NET_TRAVERSAL_TIME (5.6 s)."""
        return 2 * self.net_traversal_time_s

    def ring_traversal_time_s(self, ttl: int) -> float:
        """RING_TRAVERSAL_TIME = 2 * NODE_TRAVERSAL_TIME * (TTL_VALUE + TIMEOUT_BUFFER),
        with TTL_VALUE the IP TTL of the RREQ (§6.4): 0.24 s at TTL 1."""
        return 2 * self.node_traversal_time_s * (ttl + self.timeout_buffer)

    @property
    def delete_period_s(self) -> float:
        """DELETE_PERIOD = K * max(ACTIVE_ROUTE_TIMEOUT, HELLO_INTERVAL) (15 s, §10 note)."""
        return self.delete_period_k * max(self.active_route_timeout_s, self.hello_interval_s)

    @property
    def next_hop_wait_s(self) -> float:
        """NEXT_HOP_WAIT = NODE_TRAVERSAL_TIME + 10 ms (50 ms): RREP-ACK wait."""
        return self.node_traversal_time_s + 0.010

    @property
    def blacklist_timeout_s(self) -> float:
        """BLACKLIST_TIMEOUT (§10): RREQ_RETRIES * NET_TRAVERSAL_TIME, increased as the
        RFC's note says when an expanding ring search is used, to
        ``(floor((TTL_THRESHOLD - TTL_START) / TTL_INCREMENT) + 1 + RREQ_RETRIES) *
        NET_TRAVERSAL_TIME`` (16.8 s with the defaults)."""
        ttl_start = self.ttl_start
        assert ttl_start is not None  # resolved by the validator
        if ttl_start >= self.net_diameter:  # no expanding ring
            return self.rreq_retries * self.net_traversal_time_s
        rings = (self.ttl_threshold - ttl_start) // self.ttl_increment + 1
        return (rings + self.rreq_retries) * self.net_traversal_time_s

    @property
    def max_repair_ttl(self) -> int:
        """MAX_REPAIR_TTL = 0.3 * NET_DIAMETER, rounded down (10): the farthest destination
        (hops) that local repair (§6.12) is tried for."""
        return int(0.3 * self.net_diameter)

    @property
    def hello_lifetime_s(self) -> float:
        """Lifetime carried in a Hello: ALLOWED_HELLO_LOSS * HELLO_INTERVAL (2 s, §6.9)."""
        return self.allowed_hello_loss * self.hello_interval_s

    # ------------------------------------------------------------------ ring search (§6.4)
    def first_ring_ttl(self, last_hop_count: int | None) -> int:
        """IP TTL of a discovery's first RREQ: TTL_START for an unknown destination, the
        last known hop count + TTL_INCREMENT for a lost route (§6.4), at most NET_DIAMETER."""
        assert self.ttl_start is not None  # resolved by the validator
        ttl = self.ttl_start if last_hop_count is None else last_hop_count + self.ttl_increment
        return min(ttl, self.net_diameter)

    def next_ring_ttl(self, ttl: int) -> int:
        """IP TTL after a ring attempt with ``ttl`` timed out: + TTL_INCREMENT while that
        does not pass TTL_THRESHOLD, NET_DIAMETER beyond it (§6.4)."""
        nxt = ttl + self.ttl_increment
        return self.net_diameter if nxt > self.ttl_threshold else min(nxt, self.net_diameter)

    def rreq_wait_s(self, ttl: int, full_range_attempt: int) -> float:
        """How long the originator waits for an RREP after an RREQ with IP TTL ``ttl``:
        RING_TRAVERSAL_TIME below NET_DIAMETER (§6.4); at NET_DIAMETER NET_TRAVERSAL_TIME
        doubled per earlier attempt at full range (``full_range_attempt`` 0, 1, ...; binary
        exponential backoff, §6.3)."""
        if ttl < self.net_diameter:
            return self.ring_traversal_time_s(ttl)
        return self.net_traversal_time_s * 2**full_range_attempt

    def ring_ttls(self, last_hop_count: int | None = None) -> list[int]:
        """The IP TTLs of one discovery's RREQs in order, by :meth:`first_ring_ttl` and
        :meth:`next_ring_ttl`, then RREQ_RETRIES more at NET_DIAMETER (the router follows
        the same two methods). Defaults: [1, 3, 5, 7, 35, 35, 35]; with Hellos from every
        node [2, 4, 6, 35, 35, 35]; after a lost 4-hop route: [6, 35, 35, 35]."""
        ttls = [self.first_ring_ttl(last_hop_count)]
        while ttls[-1] < self.net_diameter:
            ttls.append(self.next_ring_ttl(ttls[-1]))
        return ttls + [self.net_diameter] * self.rreq_retries

    def rreq_waits_s(self, last_hop_count: int | None = None) -> list[float]:
        """The wait after each RREQ of :meth:`ring_ttls` (:meth:`rreq_wait_s`). Defaults:
        [0.24, 0.40, 0.56, 0.72, 2.8, 5.6, 11.2]."""
        ttls = self.ring_ttls(last_hop_count)
        rings = [t for t in ttls if t < self.net_diameter]
        return [self.rreq_wait_s(t, 0) for t in rings] + [
            self.rreq_wait_s(self.net_diameter, k) for k in range(len(ttls) - len(rings))
        ]
