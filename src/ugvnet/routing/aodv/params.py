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
    ``delete_period_k``
        K in DELETE_PERIOD = K * max(ACTIVE_ROUTE_TIMEOUT, HELLO_INTERVAL) (§10, K = 5).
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
    ttl_start: int = Field(1, ge=1, le=255)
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

    @model_validator(mode="after")
    def _consistent(self) -> AodvParams:
        if self.ttl_threshold < self.ttl_start:
            raise ValueError(
                f"ttl_threshold ({self.ttl_threshold}) must be >= ttl_start ({self.ttl_start})"
            )
        if self.net_diameter < self.ttl_threshold:
            raise ValueError(
                f"net_diameter ({self.net_diameter}) must be >= ttl_threshold "
                f"({self.ttl_threshold})"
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
    def my_route_timeout_s(self) -> float:
        """MY_ROUTE_TIMEOUT = 2 * ACTIVE_ROUTE_TIMEOUT (6 s): lifetime in a destination's RREP."""
        return 2 * self.active_route_timeout_s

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
        if self.ttl_start >= self.net_diameter:  # no expanding ring
            return self.rreq_retries * self.net_traversal_time_s
        rings = (self.ttl_threshold - self.ttl_start) // self.ttl_increment + 1
        return (rings + self.rreq_retries) * self.net_traversal_time_s

    @property
    def max_repair_ttl(self) -> int:
        """MAX_REPAIR_TTL = 0.3 * NET_DIAMETER, rounded down (10). Local repair is not
        implemented; the value is provided for completeness."""
        return int(0.3 * self.net_diameter)

    @property
    def hello_lifetime_s(self) -> float:
        """Lifetime carried in a Hello: ALLOWED_HELLO_LOSS * HELLO_INTERVAL (2 s, §6.9)."""
        return self.allowed_hello_loss * self.hello_interval_s

    def ring_ttls(self) -> list[int]:
        """The IP TTLs of one fresh discovery's RREQs in order (§6.4): TTL_START, then
        +TTL_INCREMENT while below TTL_THRESHOLD (as in ns-3, the last ring may overshoot
        it), then NET_DIAMETER for the first try at full range and each of the
        RREQ_RETRIES retries. Defaults: [1, 3, 5, 7, 35, 35, 35]."""
        ttls: list[int] = []
        ttl = self.ttl_start
        while ttl < self.net_diameter:
            ttls.append(ttl)
            if ttl >= self.ttl_threshold:
                break
            ttl += self.ttl_increment
        return ttls + [self.net_diameter] * (1 + self.rreq_retries)

    def rreq_waits_s(self) -> list[float]:
        """How long the originator waits for an RREP after each RREQ of :meth:`ring_ttls`:
        RING_TRAVERSAL_TIME for the ring attempts, then NET_TRAVERSAL_TIME doubled for
        each retry at NET_DIAMETER (binary exponential backoff, §6.3).
        Defaults: [0.24, 0.40, 0.56, 0.72, 2.8, 5.6, 11.2]."""
        ring = [t for t in self.ring_ttls() if t < self.net_diameter]
        waits = [self.ring_traversal_time_s(t) for t in ring]
        waits += [self.net_traversal_time_s * 2**k for k in range(1 + self.rreq_retries)]
        return waits
