r"""AODV-LocPred (paper §4.2): AODV whose route choice and link-break handling use contact
time (Eq. 7-8), optionally the predicted residual link lifetime from on-board EKF estimates.

:class:`LocPredRouter` subclasses :class:`~ugvnet.routing.aodv.router.AodvRouter` and only
overrides its documented hooks; everything else (sequence numbers, expanding ring, RERR
propagation, buffers, timers) is plain RFC 3561 AODV. Choices (docs/locpred.md has the
reasons):

Path comparison. Every RREQ and RREP carries a PATH_METRIC extension
(:mod:`.extensions`): the bottleneck (smallest) contact time and the bottleneck predicted
link lifetime over the links it has crossed. A receiver extends it with the link to the
neighbour it came from. Options are ranked by ``rank_key``:

- ``metric = "contact"`` (protocol ``locpred``): (bottleneck contact, -hop count);
- ``metric = "lifetime"`` (protocol ``locpred-let``): (bottleneck lifetime, bottleneck
  contact, -hop count).

Remaining ties keep the option that arrived first (AODV's rule), so plain AODV behaviour is
the limit when all metrics are equal.

Where options meet.
(1) The destination waits ``reply_window_s`` after the first copy of an RREQ, collects every
copy, and answers the best (its reverse route, i.e. the RREP's first hop, is that copy's
sender). (2) Intermediate nodes re-broadcast the first copy at once (a wait per hop would add
up along the path), but a later copy with a strictly better metric from the same flood
re-points their reverse route, so the RREP retraces the best path each node has seen.
(3) A node that receives several RREPs for the same destination sequence number keeps the
best one (its forward route, the source's choice included) -- even when it is longer, which
is the paper's 4-hop-over-3-hop example. Only strictly better metrics replace a route of the
same sequence number, and a node's advertised metric never exceeds its own current one, so
no reverse or forward route of one discovery can point back into a path that goes through the
node itself (docs/locpred.md gives the argument); a fresher sequence number wins as in the
RFC.

Local forwarding (§4.2.1, Fig. 3). A data packet without a valid route is forwarded
locally instead of being dropped or buffered for a discovery when (a) this node's link to the
route's next hop broke (link-layer feedback, or the next hop of the invalid entry is no
longer a neighbour: Fig. 3's node i), (b) this is an intermediate node whose route was
invalidated by a RERR (the packet is salvaged), or (c) the packet is already being forwarded
locally. A source whose route was invalidated by a RERR, timed out, or never existed
discovers as in AODV. The packet goes to the best current neighbour, in this order: the
destination itself if it is a neighbour; neighbours known to have a route to the destination
(they sent us an RREP for it or a copy of its RREQ, within MY_ROUTE_TIMEOUT), ranked by their
advertised metric extended by our link to them; then every other neighbour, ranked by contact
time (``locpred``) or predicted lifetime then contact time (``locpred-let``); ties by
ascending address. Never a node in ``packet.visited`` (the source and every node that
has held it, so also the previous hop and this node), never the failed next hop. A packet
is forwarded locally at most ``max_local_hops`` times (the header's ``local_hops`` counts
the decisions, failed transmissions included); after that, or when no neighbour is left,
the node falls back to AODV (source: buffer and discover; intermediate node: drop and RERR
to the previous hop). The same guard applies to a route whose next hop is already in
``packet.visited``, so no packet ever visits a node twice.

Failure feedback. A node remembers, per destination, who handed it locally forwarded packets
and to whom it forwarded them. A RERR for the destination from one of the latter means the
bridge failed downstream: the node passes the RERR back to the former, and a source starts
the discovery it had avoided (``local_forward_failures_reported``).

Link breaks: by default (``rerr_on_break = True``) the node that loses a neighbour still
sends the RFC's RERR to the precursors of the routes through it, so sources learn of the
break and rediscover while the packets already in flight are forwarded locally. With
``rerr_on_break = False`` (the paper read literally) it stays silent, upstream nodes keep
sending to it and it bridges every packet locally until a bridge fails; docs/locpred.md
compares both.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from ugvnet.routing.aodv.messages import (
    Extension,
    Extensions,
    Rerr,
    Rrep,
    Rreq,
    SharedDecoder,
    encode,
)
from ugvnet.routing.aodv.params import AodvParams, HelloMode
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.aodv.table import RouteEntry, seq_diff
from ugvnet.routing.base import (
    Action,
    DataPacket,
    Drop,
    DropReason,
    LocationEstimate,
    SendControl,
    SetTimer,
)
from ugvnet.routing.locpred.contact import ContactTable, sample_of, sample_window
from ugvnet.routing.locpred.extensions import (
    EMPTY_PATH,
    KINEMATIC_STATE_TYPE,
    PATH_METRIC_TYPE,
    ExtensionDecodeError,
    KinematicState,
    PathMetric,
)
from ugvnet.routing.locpred.let import link_lifetime_xy, sigma_summary_scalar

#: LocPred counters added to ``stats``.
LOCPRED_STAT_NAMES = (
    "local_forwards",  # data packets handed to a neighbour by the contact-time rule
    "local_forwards_known_route",  # ... of which to a neighbour known to have a route
    "local_forward_fallbacks",  # no eligible neighbour or hop budget spent: AODV behaviour
    "discoveries_avoided",  # source link breaks bridged locally without a discovery
    "local_forward_failures_reported",  # bridges that failed (RERR back): source discovers
    "rerr_avoided",  # RERRs AODV would have sent (link break, no route) but we forwarded
    "loop_guard_diversions",  # route next hop already visited: forwarded locally instead
    "loop_drops",  # visited-node guard left no option at all (drop, reason "loop")
    "rreq_copies_collected",  # RREQ copies considered by a destination's reply window
    "reverse_route_switches",  # later RREQ copies that re-pointed a reverse route
    "forward_route_switches",  # RREPs that replaced a same-seq route by a better one
    "let_predictions",  # predicted link lifetimes recorded for the error metric
    # contact-time statistics (sums and counts, so that they add up over nodes):
    "contacts_ended",  # neighbour contacts that ended (expiry or link loss)
    "contact_samples_ended_total",  # sum of their final c_uv: mean = total / contacts_ended
    "data_tx_contact_total",  # sum of c_uv of the next hop over data transmissions
    "data_tx_contact_count",  # data transmissions: mean next-hop contact = total / count
)

Metric = Literal["contact", "lifetime"]

# Every receiver of one transmission holds the same decoded message and so the same
# extension data bytes: they share one parsed (frozen) extension value.
_decode_path_metric = SharedDecoder(PathMetric.decode).__call__
_decode_kinematic_state = SharedDecoder(KinematicState.decode).__call__


class LocPredParams(AodvParams):
    """AODV parameters plus LocPred's own (RFC defaults for everything AODV).

    Differences from AODV's defaults: every node sends a Hello every HELLO_INTERVAL
    (``hello_mode = "all"``, not suppressed by other broadcasts), because contact time counts
    Hellos per sample and local forwarding needs to know all neighbours. The number of silent
    samples after which a neighbour and its routes expire is ALLOWED_HELLO_LOSS (paper: 2).

    ``metric``: what ranks options, ``"contact"`` (locpred) or ``"lifetime"`` (locpred-let).
    ``reply_window_s``: how long a destination collects RREQ copies before it answers.
    ``max_local_hops``: local-forwarding decisions allowed per packet before falling back.
    ``rerr_on_break``: send the RFC's RERR at once when a neighbour is lost (default: yes;
    ``False`` is the paper read literally: stay silent, forward locally, and send the RERR
    only when local forwarding falls back). ``source_rediscovery``: a source whose own link
    broke also starts a discovery in the background while it forwards locally (default: no,
    as the paper: it discovers only when the bridge is reported to have failed).
    ``range_m``, ``k_sigma``, ``lifetime_cap_s``: the link-lifetime prediction
    (:func:`.let.link_lifetime`). ``record_interval_s``: at most one prediction per
    neighbour per interval is kept for the prediction-error metric.
    """

    hello_mode: HelloMode = "all"
    hello_suppressed_by_broadcast: bool = False
    metric: Metric = "contact"
    reply_window_s: float = Field(0.05, ge=0, le=60.0)
    max_local_hops: int = Field(8, ge=0, le=255)
    rerr_on_break: bool = True
    source_rediscovery: bool = False
    range_m: float = Field(250.0, gt=0, le=1e6)
    k_sigma: float = Field(0.5, ge=0, le=100.0)
    lifetime_cap_s: float = Field(60.0, gt=0, le=1e5)
    record_interval_s: float = Field(5.0, ge=1e-2, le=1e6)


class LocPredLetParams(LocPredParams):
    """Parameters of protocol ``locpred-let``: :class:`LocPredParams` ranking by lifetime."""

    metric: Metric = "lifetime"


@dataclass(slots=True)
class _Copy:
    """One RREQ copy waiting in a destination's reply window."""

    key: tuple
    order: int
    rreq: Rreq
    sender: int
    ttl: int


@dataclass(slots=True)
class _Option:
    """A neighbour known to have a route to some destination, with its metric."""

    metric: PathMetric
    hop_count: int
    until_s: float


@dataclass(slots=True)
class _Kinematics:
    """A neighbour's last advertised state and when it was heard (s)."""

    state: KinematicState
    heard_s: float
    last_record_s: float = -math.inf


class LocPredRouter(AodvRouter):
    """One node's AODV-LocPred router (see the module docstring).

    Public state beyond AODV's: ``contacts`` (:class:`~.contact.ContactTable`),
    ``predictions`` (``(time s, neighbour, predicted lifetime s)`` kept for the
    prediction-error metric), ``stats`` with :data:`LOCPRED_STAT_NAMES` added.
    """

    def __init__(self, address: int, params: LocPredParams | None = None) -> None:
        p = params if params is not None else LocPredParams()
        super().__init__(address, p)
        self.params: LocPredParams = p
        self.contacts = ContactTable(expiry_samples=p.allowed_hello_loss)
        self.stats.update(dict.fromkeys(LOCPRED_STAT_NAMES, 0))
        self.predictions: list[tuple[float, int, float]] = []
        self._interval = p.hello_interval_s
        self._route_metric: dict[int, tuple[int, PathMetric]] = {}  # dest -> (seq, metric)
        self._flood_best: dict[tuple[int, int], tuple[tuple, float]] = {}  # (orig, id)
        self._windows: dict[tuple[int, int], list[_Copy]] = {}
        self._options: dict[int, dict[int, _Option]] = {}  # dest -> neighbour -> option
        # neighbour -> the destinations it has an option for (a lost neighbour's options go
        # without a pass over every destination)
        self._option_dests: dict[int, set[int]] = {}
        self._episodes: set[int] = set()  # destinations a source is bridging locally
        # local-forwarding memory per destination: who handed us packets (None: we are the
        # source) and to whom we forwarded them, for passing failures (RERRs) back
        self._walk_up: dict[int, set[int | None]] = {}
        self._walk_down: dict[int, set[int]] = {}
        # own estimate: (time s, 6-state mean, sigma_p m, sigma_v m/s)
        self._own: tuple[float, tuple[float, ...], float, float] | None = None
        self._kin: dict[int, _Kinematics] = {}
        self._order = 0
        self._local_send = False
        self._expired_sample: int | None = None
        # the current sample and the exact time window it covers (empty until first used)
        self._sample_k = 0
        self._sample_lo = math.inf
        self._sample_hi = -math.inf
        # the last _received_metric: (extensions, sender, instant, metric)
        self._metric_memo: tuple[Extensions, int, float, PathMetric] | None = None
        # derived constants, computed once (per-reception paths)
        self._by_lifetime = p.metric == "lifetime"
        assert p.my_route_timeout_s is not None  # resolved by AodvParams' validator
        self._option_keep_s: float = p.my_route_timeout_s
        self._range_m, self._k_sigma, self._cap_s = p.range_m, p.k_sigma, p.lifetime_cap_s
        self._record_interval_s = p.record_interval_s

    # ================================================================== contact time
    def _sample(self, now: float) -> int:
        # Every reception comes at a new instant but the sample changes once per
        # HELLO_INTERVAL: inside the current sample's window no division is needed.
        if not self._sample_lo <= now < self._sample_hi:
            k = self._sample_k = sample_of(now, self._interval)
            self._sample_lo, self._sample_hi = sample_window(k, self._interval)
        return self._sample_k

    def _expire(self, now: float) -> None:
        """Drop neighbours silent for ALLOWED_HELLO_LOSS samples (contact statistics kept)."""
        sample = self._sample(now)
        if sample == self._expired_sample:
            return
        self._expired_sample = sample
        for c in self.contacts.expire_records(sample):
            self.stats["contacts_ended"] += 1
            self.stats["contact_samples_ended_total"] += c.count

    def contact(self, neighbour: int, now: float) -> int:
        """c_uv(k) of ``neighbour`` at ``now`` (0 when not a current neighbour)."""
        if not self._sample_lo <= now < self._sample_hi or self._sample_k != self._expired_sample:
            self._expire(now)  # (else this sample is already expired)
        return self.contacts.contact(neighbour)

    def routing_rows(self, now: float) -> list[tuple[int, int, int]]:
        """The routing table of Fig. 3: ``(destination, next hop, contact time)`` for every
        valid route, sorted by destination; contact time is that of the next-hop link."""
        self._expire(now)
        return [
            (e.dest, e.next_hop, self.contacts.contact(e.next_hop))
            for e in self.routes.entries(now)
            if e.is_valid(now)
        ]

    # ================================================================== link metrics
    def link_lifetime_s(self, neighbour: int, now: float) -> float:
        """Predicted residual lifetime of the link to ``neighbour`` (s), from our own
        estimate and the one on its last Hello, both extrapolated to ``now`` at constant
        velocity; 0 when either estimate is missing."""
        kin = self._kin.get(neighbour)
        own = self._own
        if kin is None or own is None:
            return 0.0
        t_own, x, sp_own, sv_own = own
        s = kin.state
        dt_own = now - t_own
        dt_nbr = now - s.time_s
        vx, vy = s.vx_mps, s.vy_mps
        sv_nbr = s.sigma_v_mps
        return link_lifetime_xy(
            s.x_m + vx * dt_nbr - (x[0] + x[1] * dt_own),  # relative position (m)
            s.y_m + vy * dt_nbr - (x[3] + x[4] * dt_own),
            vx - x[1],  # relative velocity (m/s)
            vy - x[4],
            self._range_m,
            # the extrapolation itself adds sigma_v * age to each position uncertainty
            math.hypot(sp_own + sv_own * dt_own, s.sigma_p_m + sv_nbr * dt_nbr),
            math.hypot(sv_own, sv_nbr),
            self._k_sigma,
            self._cap_s,
        )

    def link_metric(self, neighbour: int, now: float) -> PathMetric:
        """The metric of the one link to ``neighbour``: its contact time and lifetime."""
        life = self.link_lifetime_s(neighbour, now) if self._by_lifetime else math.inf
        return PathMetric(self.contact(neighbour, now), life)

    def rank_key(self, metric: PathMetric, hop_count: int) -> tuple:
        """Sort key of an option: larger is better (see the module docstring)."""
        if self._by_lifetime:
            return (metric.lifetime_s, metric.contact_samples, -hop_count)
        return (metric.contact_samples, -hop_count)

    def _received_metric(self, message: Rreq | Rrep, sender: int, now: float) -> PathMetric:
        """The message's path metric extended by our link to ``sender``."""
        # One reception asks up to three times (copy ranking, route update, the forwarded
        # message's extension, which carries the same extensions tuple): compute once per
        # (extensions, sender, instant). The hooks that change the inputs (contacts, own
        # and neighbours' estimates) clear the memo.
        extensions = message.extensions
        memo = self._metric_memo
        if memo is not None and memo[0] is extensions and memo[1] == sender and memo[2] == now:
            return memo[3]
        m = EMPTY_PATH
        for ext in extensions:
            if ext.type == PATH_METRIC_TYPE:
                try:
                    m = _decode_path_metric(ext.data)
                except ExtensionDecodeError:
                    self.stats["control_malformed"] += 1
                break
        # link_metric's two values, without building its PathMetric (every RREQ copy), and
        # contact() inlined: expire first unless this sample is expired already
        life = self.link_lifetime_s(sender, now) if self._by_lifetime else math.inf
        if not self._sample_lo <= now < self._sample_hi or self._sample_k != self._expired_sample:
            self._expire(now)
        metric = m.extend(self.contacts.contact(sender), life)
        self._metric_memo = (extensions, sender, now, metric)
        return metric

    @staticmethod
    def _with_metric(extensions: Extensions, metric: PathMetric) -> Extensions:
        data = metric.encode()
        if not extensions:  # originated here
            return (Extension(PATH_METRIC_TYPE, data),)
        if len(extensions) == 1 and extensions[0].type == PATH_METRIC_TYPE:  # forwarded
            if extensions[0].data == data:  # unchanged: _with_extensions keeps the message
                return extensions
            return (Extension(PATH_METRIC_TYPE, data),)
        kept = tuple(e for e in extensions if e.type != PATH_METRIC_TYPE)
        return kept + (Extension(PATH_METRIC_TYPE, data),)

    def _remember_option(
        self, dest: int, neighbour: int, metric: PathMetric, hops: int, now: float
    ) -> None:
        options = self._options.get(dest)
        if options is None:
            options = self._options[dest] = {}
        option = options.get(neighbour)
        until_s = now + self._option_keep_s
        if option is None:
            options[neighbour] = _Option(metric, hops, until_s)
            dests = self._option_dests.get(neighbour)
            if dests is None:
                self._option_dests[neighbour] = {dest}
            else:
                dests.add(dest)
        else:  # updated in place: one option per (destination, neighbour) at a time
            option.metric, option.hop_count, option.until_s = metric, hops, until_s

    # ================================================================== RREQ hooks
    def on_first_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        metric = self._received_metric(rreq, sender, now)
        hop = rreq.hop_count + 1
        self._remember_option(rreq.orig, sender, metric, hop, now)
        self._prune_floods(now)
        key = self.rank_key(metric, hop)
        flood = (rreq.orig, rreq.rreq_id)
        self._flood_best[flood] = (key, now)
        if rreq.dest == self.address and self.params.reply_window_s > 0:
            self._order += 1
            self._windows[flood] = [_Copy(key, self._order, rreq, sender, ttl)]
            self.stats["rreq_copies_collected"] += 1
            return [
                SetTimer(
                    ("locpred.window", rreq.orig, rreq.rreq_id), now + self.params.reply_window_s
                )
            ]
        return self.process_rreq(now, rreq, sender, ttl)

    def on_duplicate_rreq(self, now: float, rreq: Rreq, sender: int, ttl: int) -> list[Action]:
        if rreq.orig == self.address:
            return []
        metric = self._received_metric(rreq, sender, now)
        hop = rreq.hop_count + 1
        self._remember_option(rreq.orig, sender, metric, hop, now)
        key = self.rank_key(metric, hop)
        flood = (rreq.orig, rreq.rreq_id)
        # (windows are open only at a destination, briefly: most copies skip the lookup)
        window = self._windows.get(flood) if self._windows else None
        if window is not None:
            self._order += 1
            window.append(_Copy(key, self._order, rreq, sender, ttl))
            self.stats["rreq_copies_collected"] += 1
            return []
        best = self._flood_best.get(flood)
        if best is None or key <= best[0]:
            return []
        # A strictly better copy of the same flood: re-point the reverse route to it.
        rev = self.routes.valid(rreq.orig, now)
        if rev is None or not rev.valid_seq or seq_diff(rev.dest_seq, rreq.orig_seq) != 0:
            return []
        self._flood_best[flood] = (key, now)
        if rev.next_hop != sender and self.repoint_route(now, rreq.orig, sender, hop):
            self._route_metric[rreq.orig] = (rreq.orig_seq, metric)
            self.stats["reverse_route_switches"] += 1
        return []

    def _close_window(self, now: float, orig: int, rreq_id: int) -> list[Action]:
        copies = self._windows.pop((orig, rreq_id), None)
        if not copies:
            return []
        best = max(copies, key=lambda c: (c.key, -c.order))
        self._route_metric.pop(orig, None)
        return self.process_rreq(now, best.rreq, best.sender, best.ttl)

    def _prune_floods(self, now: float) -> None:
        keep = self.params.path_discovery_time_s
        if len(self._flood_best) > 64:
            self._flood_best = {k: v for k, v in self._flood_best.items() if now - v[1] <= keep}

    def should_update_route(
        self,
        now: float,
        entry: RouteEntry | None,
        seq: int | None,
        hop_count: int,
        next_hop: int,
        message: Rreq | Rrep,
    ) -> bool:
        """RFC freshness first; at an equal sequence number a valid route is replaced only
        by a strictly better metric (even a longer path), instead of a shorter hop count."""
        dest = message.orig if isinstance(message, Rreq) else message.dest
        metric = self._received_metric(message, next_hop, now)
        if (
            entry is not None
            and entry.valid_seq
            and seq is not None
            and entry.is_valid(now)
            and seq_diff(seq, entry.dest_seq) == 0
        ):
            known = self._route_metric.get(dest)
            if next_hop == entry.next_hop and hop_count <= entry.hop_count:
                accept = True  # the same route again (e.g. the RREP over a Hello route)
            elif known is None or known[0] != seq:
                accept = False  # same-seq route of unknown quality (e.g. a Hello route)
            else:
                accept = self.rank_key(metric, hop_count) > self.rank_key(known[1], entry.hop_count)
                if accept and isinstance(message, Rrep):
                    self.stats["forward_route_switches"] += 1
        else:
            accept = super().should_update_route(now, entry, seq, hop_count, next_hop, message)
        if isinstance(message, Rrep):
            self._remember_option(dest, next_hop, metric, hop_count, now)
        if accept and seq is not None:
            self._route_metric[dest] = (seq, metric)
        return accept

    # ================================================================== extensions
    def outgoing_rreq_extensions(
        self, now: float, rreq: Rreq, received_from: int | None
    ) -> Extensions:
        if received_from is None:
            return self._with_metric(rreq.extensions, EMPTY_PATH)
        return self._with_metric(rreq.extensions, self._received_metric(rreq, received_from, now))

    def outgoing_rrep_extensions(
        self, now: float, rrep: Rrep, received_from: int | None, next_hop: int
    ) -> Extensions:
        if received_from is None:
            # Generated here: as destination the path so far is empty; as an intermediate
            # node answering from its route, it is that route's metric.
            if rrep.dest == self.address:
                return self._with_metric(rrep.extensions, EMPTY_PATH)
            known = self._route_metric.get(rrep.dest)
            route = self.routes.valid(rrep.dest, now)
            if known is not None and route is not None and known[0] == route.dest_seq:
                metric = known[1]
            elif route is not None:  # e.g. a Hello route: all we know is its first link
                metric = self.link_metric(route.next_hop, now)
            else:
                metric = EMPTY_PATH
            return self._with_metric(rrep.extensions, metric)
        return self._with_metric(rrep.extensions, self._received_metric(rrep, received_from, now))

    def hello_extensions(self, now: float) -> Extensions:
        if self.params.metric != "lifetime" or self._own is None:
            return ()
        t, x, sp, sv = self._own
        dt = now - t
        state = KinematicState(
            now, x[0] + x[1] * dt, x[3] + x[4] * dt, x[1], x[4], sp + sv * dt, sv
        )
        return (Extension(KINEMATIC_STATE_TYPE, state.encode()),)

    # ================================================================== Hellos, estimates
    def on_hello(self, now: float, sender: int, hello: Rrep) -> list[Action]:
        self._metric_memo = None  # the contact (and, with lifetimes, the estimate) changes
        # expire first unless this sample is expired already; then _sample_k is now's sample
        if not self._sample_lo <= now < self._sample_hi or self._sample_k != self._expired_sample:
            self._expire(now)
        self.contacts.heard(sender, self._sample_k)
        for ext in hello.extensions:
            if ext.type != KINEMATIC_STATE_TYPE:
                continue
            try:
                state = _decode_kinematic_state(ext.data)
            except ExtensionDecodeError:
                self.stats["control_malformed"] += 1
                break
            kin = self._kin.get(sender)
            if kin is None:
                kin = self._kin[sender] = _Kinematics(state, now)
            else:
                kin.state, kin.heard_s = state, now
            if self._own is not None and now - kin.last_record_s >= self._record_interval_s:
                kin.last_record_s = now
                self.predictions.append((now, sender, self.link_lifetime_s(sender, now)))
                self.stats["let_predictions"] += 1
            break
        return []

    def on_neighbour_lost(self, now: float, neighbour: int) -> list[Action]:
        self._metric_memo = None
        ended = self.contacts.record(neighbour)
        if ended is not None:
            self.contacts.remove(neighbour)
            self.stats["contacts_ended"] += 1
            self.stats["contact_samples_ended_total"] += ended.count
        self._kin.pop(neighbour, None)
        for dest in self._option_dests.pop(neighbour, ()):
            del self._options[dest][neighbour]
        return []

    def report_link_break(self, now: float, neighbour: int) -> bool:
        """With ``rerr_on_break = False`` no RERR goes out when a neighbour is lost:
        upstream keeps sending to us and we forward locally (RERR only on fallback)."""
        return self.params.rerr_on_break

    def known_extension_types(self) -> set[int]:
        return super().known_extension_types() | {PATH_METRIC_TYPE, KINEMATIC_STATE_TYPE}

    def on_location_estimate(self, now: float, event: LocationEstimate) -> list[Action]:
        self._metric_memo = None
        sp, sv = sigma_summary_scalar(event.cov)
        self._own = (now, event.state, sp, sv)
        return []

    def on_timer(self, now: float, key: Hashable) -> list[Action]:
        if isinstance(key, tuple) and key and key[0] == "locpred.window":
            return self._close_window(now, key[1], key[2])
        return super().on_timer(now, key)

    # ================================================================== local forwarding
    def local_candidates(
        self, now: float, packet: DataPacket, exclude: set[int]
    ) -> list[tuple[int, bool]]:
        """Eligible neighbours for ``packet``, best first, each with whether it is known to
        have a route to the destination (see the module docstring for the order)."""
        self._expire(now)
        alive = self.current_neighbours(now)
        banned = set(packet.visited) | exclude | {self.address}
        eligible = [v for v in self.contacts.neighbours() if v in alive and v not in banned]
        if not eligible:
            return []
        dst = packet.dst
        if dst in eligible:
            return [(dst, True)] + [(v, False) for v in self._by_link(eligible, now) if v != dst]
        opts = self._options.get(dst, {})
        known = []
        for v in eligible:
            o = opts.get(v)
            if o is not None and o.until_s >= now:
                link = self.link_metric(v, now)
                m = o.metric.extend(link.contact_samples, link.lifetime_s)
                known.append((self.rank_key(m, o.hop_count), -v, v))
        known.sort(reverse=True)
        known_ids = [v for _, _, v in known]
        rest = [v for v in self._by_link(eligible, now) if v not in set(known_ids)]
        return [(v, True) for v in known_ids] + [(v, False) for v in rest]

    def _by_link(self, neighbours: list[int], now: float) -> list[int]:
        if self.params.metric == "lifetime":
            return sorted(
                neighbours,
                key=lambda v: (-self.link_lifetime_s(v, now), -self.contacts.contact(v), v),
            )
        return sorted(neighbours, key=lambda v: (-self.contacts.contact(v), v))

    def forward_without_route(
        self,
        now: float,
        packet: DataPacket,
        came_from: int | None,
        broken_next_hop: int | None,
    ) -> list[Action]:
        """Local forwarding by contact time (Fig. 3), AODV's default as the fallback."""
        exclude = set() if broken_next_hop is None else {broken_next_hop}
        if came_from is not None:
            exclude.add(came_from)
        used = packet.local_hops
        if used == 0 and not self._route_lost(now, packet.dst, came_from, broken_next_hop):
            return super().forward_without_route(now, packet, came_from, broken_next_hop)
        cands = (
            self.local_candidates(now, packet, exclude) if used < self.params.max_local_hops else []
        )
        if not cands:
            self.stats["local_forward_fallbacks"] += 1
            return self._fallback(now, packet, came_from, broken_next_hop)
        nxt, known = cands[0]
        packet = packet.with_routing(packet.ttl, packet.hops, packet.visited, used + 1)
        self._walk_up.setdefault(packet.dst, set()).add(came_from)
        self._walk_down.setdefault(packet.dst, set()).add(nxt)
        self.stats["local_forwards"] += 1
        if known:
            self.stats["local_forwards_known_route"] += 1
        actions: list[Action] = []
        if came_from is None:
            if packet.dst not in self._episodes:
                self._episodes.add(packet.dst)
                self.stats["discoveries_avoided"] += 1
            if self.params.source_rediscovery:
                actions += self.start_discovery(now, packet.dst)
        else:
            self.stats["rerr_avoided"] += 1
        self._local_send = True
        try:
            actions += self.send_data(now, packet, nxt, came_from)
        finally:
            self._local_send = False
        return actions

    def _route_lost(
        self, now: float, dst: int, came_from: int | None, broken_next_hop: int | None
    ) -> bool:
        """Whether a packet without a route should be forwarded locally (not by AODV).

        Yes when its next hop's link broke here (link-layer feedback, or the invalid route's
        next hop is no longer a neighbour), and at an intermediate node also when the
        route was invalidated by a RERR (salvage the packet in flight). A source whose
        route was invalidated by a RERR (its own link is fine: the failure is downstream
        and was reported), timed out, or never existed discovers as in AODV.
        """
        if broken_next_hop is not None:
            return True
        old = self.routes.get(dst, now)
        if old is None or old.is_valid(now):
            return False
        if came_from is not None:
            return True
        return old.next_hop not in self.current_neighbours(now)

    def on_rerr(self, now: float, rerr: Rerr, sender: int) -> list[Action]:
        """A RERR from a neighbour we forwarded packets to locally means that local
        forwarding failed there; pass it back to whoever handed us those packets (or, at
        their source, start a discovery)."""
        actions: list[Action] = []
        if not self._walk_down:
            return actions
        for dest, seq in rerr.unreachable:
            down = self._walk_down.get(dest)
            if down is None or sender not in down:
                continue
            ups = self._walk_up.pop(dest, set())
            del self._walk_down[dest]
            for up in sorted(ups, key=lambda u: -1 if u is None else u):
                if up is None:  # we are the source: the bridge failed, discover after all
                    if dest in self._episodes:
                        self._episodes.discard(dest)
                        self.stats["discoveries_avoided"] -= 1
                    self.stats["local_forward_failures_reported"] += 1
                    actions += self.start_discovery(now, dest)
                elif up != sender:
                    self.stats["rerr_sent"] += 1
                    actions.append(SendControl(encode(Rerr(((dest, seq),))), up, 1, jitter=False))
        return actions

    def _fallback(
        self, now: float, packet: DataPacket, came_from: int | None, broken: int | None
    ) -> list[Action]:
        if came_from is None or self.params.rerr_on_break:
            return super().forward_without_route(now, packet, came_from, broken)
        # No RERR went out when the link broke (precursors were cleared): AODV's "no route
        # here" branch sends it to the previous hop now, and drops with reason link_break
        # because the (invalid) route entry still exists.
        return super().forward_without_route(now, packet, came_from, None)

    def send_data(
        self, now: float, packet: DataPacket, next_hop: int, came_from: int | None
    ) -> list[Action]:
        """AODV's transmission, guarded: a next hop already visited by the packet is never
        used (the packet is forwarded locally instead, or dropped with reason ``loop``)."""
        if next_hop in packet.visited or next_hop == self.address:
            if self._local_send:  # cannot happen: candidates exclude visited nodes
                return [Drop(packet, DropReason.LOOP)]
            self.stats["loop_guard_diversions"] += 1
            cands = (
                self.local_candidates(now, packet, {next_hop})
                if packet.local_hops < self.params.max_local_hops
                else []
            )
            if not cands:
                self.stats["loop_drops"] += 1
                return [Drop(packet, DropReason.LOOP)]
            packet = packet.with_routing(
                packet.ttl, packet.hops, packet.visited, packet.local_hops + 1
            )
            self.stats["local_forwards"] += 1
            next_hop = cands[0][0]
        elif not self._local_send:
            if came_from is None:
                self._episodes.discard(packet.dst)  # the source has a working route again
            if packet.dst in self._walk_down:  # routed normally again: forget the walk
                del self._walk_down[packet.dst]
                self._walk_up.pop(packet.dst, None)
        self.stats["data_tx_contact_total"] += self.contacts.contact(next_hop)
        self.stats["data_tx_contact_count"] += 1
        return super().send_data(now, packet, next_hop, came_from)
