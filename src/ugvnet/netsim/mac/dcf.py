"""The ``dcf`` MAC: IEEE 802.11-2016 §10.3 distributed coordination function for 802.11b,
over the interference PHY (:class:`~ugvnet.netsim.phy.sinr.SinrPhy`).

Timing (:class:`~ugvnet.netsim.config.DcfConfig`, defaults of 802.11b, §16.4.4):
slot 20 us, SIFS 10 us, DIFS = SIFS + 2 slots = 50 us, and EIFS = SIFS + ACK airtime at
1 Mb/s (the lowest mandatory rate) + DIFS = 364 us instead of DIFS after a frame the node
received in error (until it next receives a frame correctly), counted from the instant the
medium turns idle (``eifs_start = "idle"``) or, as ns-3 3.44 does, from the end of the
erroneous frame while the medium also has to have been idle for DIFS (``"error-end"``: a
collision's later frame that outlasts the first no longer delays the EIFS). Every PPDU is
the long PLCP preamble and header (192 us) followed by the MPDU at its rate; an MPDU is the
IP datagram plus 36 bytes (MAC header 24, LLC/SNAP 8, FCS 4); ACK and CTS are 14 bytes,
RTS 20.

Channel access
    A node that gets a frame while it has no backoff pending and its medium (CCA, own
    transmission and NAV) has been idle for at least DIFS (EIFS) sends it at once;
    otherwise it draws a backoff of ``U{0..CW}`` slots. With ``arrival_access = "defer"``
    (ns-3 3.44's ``ChannelAccessManager``) a frame that finds the medium idle instead waits
    DIFS from its arrival (or the EIFS, if that ends later) and goes with no backoff, also
    when the medium turns busy meanwhile (then DIFS after it turns idle): a relay forwards
    DIFS after its own ACK; only a frame that finds the medium busy draws a backoff. The
    backoff counts down one slot per
    slot of idle medium starting DIFS (EIFS) after the medium turns idle, and freezes
    (keeping the slots not yet counted) whenever the medium turns busy. The frame goes on
    the air when the count reaches zero; a node whose count ends in the slot in which
    another node starts cannot have sensed it, so both transmit. After every transmission
    (success, broadcast, or a frame dropped at the retry limit) the node draws a new
    backoff from CW and counts it down even with nothing to send (post-backoff).

Unicast
    DATA at ``data_rate_bps`` with Duration = SIFS + ACK; the receiver answers SIFS after
    the DATA with an ACK at ``basic_rate_bps`` (with ``response_rate_bps``: at the highest
    rate not above it nor above the DATA's, §10.6.6.5; ns-3 3.44's 802.11b answers 11 Mb/s
    DATA at 11 Mb/s), a real frame that can be lost or collide, whatever its own medium
    state. The sender waits ACKTimeout = SIFS + slot + 192 us
    (aRxPHYStartDelay) for the ACK to start, then until its end; a missing or corrupted ACK
    doubles CW (``CW <- min(2 CW + 1, cw_max)``) and counts a retry. A frame is dropped,
    and the router gets :class:`~ugvnet.routing.base.LinkFailure`, when its retry count
    reaches ``short_retry_limit`` (``long_retry_limit`` for the DATA of an RTS/CTS
    exchange): 7 (4) transmissions in total. CW returns to ``cw_min`` after a success or a
    drop. Receivers discard duplicates (a retry of a frame they already have, whose ACK was
    lost) by the sender's sequence number but still acknowledge them.

Broadcast
    At ``basic_rate_bps``, Duration 0, no ACK, no retry.

NAV and RTS/CTS
    A node that decodes a frame addressed to another node sets its NAV to the frame's end
    plus its Duration and treats the medium as busy until then. With
    ``rts_threshold_bytes`` set, an MPDU longer than it is preceded by RTS (Duration
    covering CTS, DATA, ACK and 3 SIFS); the receiver answers CTS (at the ACK's rule, capped
    by the RTS's basic rate) after SIFS if its NAV is
    idle; the sender sends the DATA SIFS after the CTS. A missing CTS counts against the
    short retry limit, a missing ACK after CTS against the long one.

Queue
    The node driver's FIFO transmit queue (``link.queue_frames``) is the MAC queue: the MAC
    holds one frame at a time; a full queue drops and counts the frame. With
    ``queue_lifetime_s`` set (off by default; ns-3's WifiMacQueue MaxDelay is 0.5 s), a
    frame that has not been transmitted within that time of entering the queue is
    discarded when the MAC wins channel access for it, and so is every frame queued behind
    it that has outstayed the lifetime too; the first one that has not is sent in the same
    access, and when none is left the node draws a post-backoff. A frame that has been
    transmitted once is never cut short (ns-3 skips in-flight MPDUs), so retries run to the
    retry limit. A discarded unicast reaches the router as
    :class:`~ugvnet.routing.base.LinkFailure` with ``queue_expiry_feedback`` (ns-3 3.44's
    AODV treats every MAC drop so); otherwise it is counted (``frames_expired``, and a data
    frame as the drop reason ``queue_expired``). ns-3 also removes expired frames when it
    looks at the queue after a transmission; here they wait for the access.

Propagation delay (``dcf.propagation_delay``, off by default)
    Off, every node sees a frame from its start to its end. On, a receiver at distance d
    (at the frame's start) sees it from start + d/c to end + d/c (c =
    ``channel.propagation_speed_mps``), as ns-3's ``ConstantSpeedPropagationDelayModel``:
    its carrier sense turns busy, its backoff freezes, its PHY locks on, sums the power and
    decodes, and its NAV, EIFS, delivery and the ACK or CTS it answers (SIFS later) all
    start from those instants. So two nodes that start less than d/c apart both transmit
    (neither has heard the other yet), and a unicast exchange takes 2 d/c longer (the ACK's
    round trip, inside ACKTimeout's slot). Each receiver is handled at its own instant, in
    the order one event per receiver scheduled at the frame's start would have: one
    kernel event per frame for its arrivals and one for its departures, which move the
    clock receiver by receiver (:meth:`~ugvnet.netsim.kernel.Kernel.advance`) while no
    other event comes first, and are rescheduled where one does.

Omitted: fragmentation, the retry bit and duplicate caches keyed on more than the last
sequence number per sender, PCF/HCF/EDCA, rate adaptation, power saving, beacons, and
the preamble-detection period (4 us in ns-3, as we read it) before a frame turns the
medium busy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np

from ugvnet.netsim.channel import Channel
from ugvnet.netsim.config import LinkConfig
from ugvnet.netsim.frame import CONTROL, DATA, Frame, FrameRecorder, FrameSink, dsss_airtime_s
from ugvnet.netsim.kernel import Handle, Kernel
from ugvnet.netsim.mac.backoff import BackoffDraws
from ugvnet.netsim.metrics import MetricsCollector
from ugvnet.netsim.phy.sinr import Signal, SinrPhy
from ugvnet.netsim.topology import PositionTable
from ugvnet.routing.base import BROADCAST, ControlReceived

#: MPDU kinds on the air.
MPDU_DATA, MPDU_ACK, MPDU_RTS, MPDU_CTS = 0, 1, 2, 3
ACK_BYTES = CTS_BYTES = 14
RTS_BYTES = 20

#: Slack (s) when comparing instants built from sums of slots and frame durations.
_EPS_S = 1e-9


class Mpdu:
    """What the MAC put on the air: its kind, the IP frame it carries (DATA), the
    transmitter and addressee, the Duration field (s) and the sender's sequence number."""

    __slots__ = ("kind", "frame", "src", "dst", "duration_s", "seq")

    def __init__(
        self, kind: int, frame: Frame | None, src: int, dst: int, duration_s: float, seq: int
    ) -> None:
        self.kind = kind
        self.frame = frame
        self.src = src
        self.dst = dst
        self.duration_s = duration_s
        self.seq = seq


class _Flight:
    """A frame on the air with propagation delay: its receivers' delays (s, order of
    :meth:`SinrPhy.start_delayed`), how many it has reached (``arrived``) and left
    (``left``; -1 before its end at the sender), and the kernel stamps of its two chains
    of instants (:meth:`~ugvnet.netsim.kernel.Kernel.stamp`: each instant is ordered
    among same-time events as if scheduled when the frame started)."""

    __slots__ = ("sig", "delays", "arrived", "left", "arrival_stamp", "departure_stamp")

    def __init__(
        self, sig: Signal, delays: list[float], arrival_stamp: int, departure_stamp: int
    ) -> None:
        self.sig = sig
        self.delays = delays
        self.arrived = 0
        self.left = -1
        self.arrival_stamp = arrival_stamp
        self.departure_stamp = departure_stamp


class DcfMac:
    """Every node's DCF over one shared :class:`SinrPhy` (module docstring)."""

    def __init__(
        self,
        kernel: Kernel,
        topology: PositionTable,
        channel: Channel,
        link: LinkConfig,
        rng: np.random.Generator,
        metrics: MetricsCollector,
        propagation_speed_mps: float,
        pcap: FrameRecorder | None = None,
    ) -> None:
        cfg = link.dcf
        n = topology.n_nodes
        self.kernel = kernel
        self.metrics = metrics
        self.pcap = pcap
        if cfg.propagation_delay:
            self.phy = SinrPhy(
                topology, channel, link.phy, rng, propagation_speed_mps=propagation_speed_mps
            )
            # (an instance attribute: with the option off, no test on the hot path)
            self._on_air = self._on_air_delayed  # type: ignore[method-assign]
        else:  # neglected: receivers see a frame from its start to its end
            self.phy = SinrPhy(topology, channel, link.phy, rng)
        # own stream for backoffs: spawning does not advance the channel generator's state
        self.backoff = BackoffDraws(rng.spawn(1)[0])
        self.nodes: Sequence[FrameSink] = []
        self._handlers: list = []  # per node, its router's handle (broadcast control)
        self.slot_s = cfg.slot_s
        self.sifs_s = cfg.sifs_s
        self.difs_s = cfg.sifs_s + 2.0 * cfg.slot_s
        self.plcp_s = cfg.plcp_s
        self.data_rate = cfg.data_rate_bps
        self.basic_rate = cfg.basic_rate_bps
        self.header_bytes = cfg.mac_header_bytes
        # ACK and CTS: the highest rate not above the response cap nor above the rate of
        # the frame answered (DATA at the data rate, RTS at the basic rate)
        if cfg.response_rate_bps is None:
            self.ack_rate = self.cts_rate = cfg.basic_rate_bps
        else:
            self.ack_rate = min(cfg.response_rate_bps, cfg.data_rate_bps)
            self.cts_rate = min(cfg.response_rate_bps, cfg.basic_rate_bps)
        self.ack_s = dsss_airtime_s(ACK_BYTES, self.ack_rate, cfg.plcp_s)
        self.cts_s = dsss_airtime_s(CTS_BYTES, self.cts_rate, cfg.plcp_s)
        self.rts_s = dsss_airtime_s(RTS_BYTES, cfg.basic_rate_bps, cfg.plcp_s)
        # EIFS uses the ACK at the lowest mandatory rate (1 Mb/s), whatever the basic rate
        lowest_ack_s = dsss_airtime_s(ACK_BYTES, 1e6, cfg.plcp_s)
        self.eifs_s = cfg.sifs_s + lowest_ack_s + self.difs_s
        # ACKTimeout = aSIFSTime + aSlotTime + aRxPHYStartDelay (the PLCP preamble+header)
        self.response_timeout_s = cfg.sifs_s + cfg.slot_s + cfg.plcp_s
        self.cw_min = cfg.cw_min
        self.cw_max = cfg.cw_max
        self.short_limit = cfg.short_retry_limit
        self.long_limit = cfg.long_retry_limit
        self.rts_threshold = cfg.rts_threshold_bytes
        self.queue_lifetime_s = cfg.queue_lifetime_s
        self.defer_on_arrival = cfg.arrival_access == "defer"
        self.eifs_from_error_end = cfg.eifs_start == "error-end"
        self.queue_expiry_feedback = cfg.queue_expiry_feedback
        # True while an expired frame's node hands over its next frame (_expire_and_pull):
        # _accept then only takes it, and _expire_and_pull decides
        self._pulling = False
        # per-node state, one owner: this object
        self.frame: list[Frame | None] = [None] * n
        self.cw = [cfg.cw_min] * n
        self.slots = [0] * n
        self.timer: list[Handle | None] = [None] * n
        self.counting = [False] * n
        self.count_start = [0.0] * n
        self.tx_at = [0.0] * n
        self.nav_until = [-math.inf] * n
        self.eifs = [False] * n
        self.eifs_end = [0.0] * n  # the last erroneous reception's end + EIFS
        self.short_retries = [0] * n
        self.long_retries = [0] * n
        self.use_rts = [False] * n
        self.after_cts = [False] * n  # the attempt in progress is the DATA after a CTS
        self.seq = [0] * n
        self.last_seq: list[dict[int, int]] = [{} for _ in range(n)]
        # the exchange in progress: a token per attempt (None: not waiting for a response)
        self.waiting: list[int | None] = [None] * n
        self.response: list[Signal | None] = [None] * n
        # with propagation delay: the flight of the response each node waits for
        self.response_flight: list[_Flight | None] = [None] * n
        self._token = 0
        self.counters = {
            "acks_sent": 0,
            "rts_sent": 0,
            "cts_sent": 0,
            "duplicates_discarded": 0,
            "receptions_errored": 0,
        }
        if cfg.queue_lifetime_s is not None:  # (a counter only where it can count)
            self.counters["frames_expired"] = 0

    @staticmethod
    def search_radius_m(link: LinkConfig, channel: Channel) -> float:
        """Farthest distance (m) at which a frame's power counts."""
        return SinrPhy.search_radius_m(channel, link.phy)

    def attach(self, nodes: Sequence[FrameSink]) -> None:
        """Connect the node drivers (index = node address)."""
        self.nodes = nodes
        self._handlers = [node.router.handle for node in nodes]

    def stats(self) -> dict[str, int]:
        """DCF counters: ACK/RTS/CTS frames sent, duplicates discarded, receptions that
        ended in error (EIFS) and receptions abandoned (half duplex, capture)."""
        out = dict(self.counters)
        out["receptions_abandoned"] = self.phy.lost - out["receptions_errored"]
        return out

    def mpdu_airtime_s(self, ip_bytes: int, rate_bps: float) -> float:
        """Airtime (s) of the DATA PPDU carrying an IP datagram of ``ip_bytes``."""
        return dsss_airtime_s(ip_bytes + self.header_bytes, rate_bps, self.plcp_s)

    # ------------------------------------------------------------------ frames in
    def transmit(self, frame: Frame, t: float) -> None:
        """Take ``frame`` from its node's queue at ``t`` (>= now)."""
        if t > self.kernel.now:
            self.kernel.schedule(t, self._accept, frame)
        else:
            self._accept(frame)

    def _accept(self, frame: Frame) -> None:
        i = frame.sender
        self.frame[i] = frame
        self.seq[i] += 1
        self.short_retries[i] = self.long_retries[i] = 0
        self.use_rts[i] = (
            frame.next_hop != BROADCAST
            and self.rts_threshold is not None
            and frame.ip_bytes + self.header_bytes > self.rts_threshold
        )
        if self.timer[i] is not None or self._pulling:
            return  # a (post-)backoff is counting or waiting: the frame goes when it ends
        now = self.kernel.now
        idle = self._idle_from(i)
        if self.defer_on_arrival:
            if idle <= now + _EPS_S:  # idle medium: DIFS from now (or the EIFS), no backoff
                self._count_down(i, max(self._ifs_end(i, idle), now + self.difs_s))
                return
        elif now + _EPS_S >= self._ifs_end(i, idle):
            self._send(i)
            return
        self._draw_backoff(i)
        self._access(i)

    # ------------------------------------------------------------------ channel access
    def _idle_from(self, i: int) -> float:
        """When the medium turns idle at node ``i`` by CCA, its own transmission and NAV."""
        t = self.phy.medium_free_at(i)
        nav = self.nav_until[i]
        return t if t > nav else nav

    def _ifs_end(self, i: int, idle: float) -> float:
        """When node ``i``'s IFS ends if its medium turns idle at ``idle``: DIFS later, or
        EIFS later after a frame it received in error; with ``eifs_start = "error-end"``
        (ns-3) the EIFS runs from that frame's end instead, and never ends before DIFS."""
        if not self.eifs[i]:
            return idle + self.difs_s
        if self.eifs_from_error_end:
            end, difs_end = self.eifs_end[i], idle + self.difs_s
            return end if end > difs_end else difs_end
        return idle + self.eifs_s

    def _draw_backoff(self, i: int) -> None:
        self.slots[i] = self.backoff.draw(self.cw[i])

    def _access(self, i: int) -> None:
        """Wait for an idle medium, then IFS, then the remaining backoff slots."""
        # _idle_from (with the PHY's medium_free_at) and _ifs written out: this runs at
        # every freeze and resume
        now = self.kernel.now
        phy = self.phy
        idle = phy.cca_until[i]
        tx = phy.tx_until[i]
        if tx > idle:
            idle = tx
        nav = self.nav_until[i]
        if nav > idle:
            idle = nav
        if idle > now + _EPS_S:
            self.counting[i] = False
            # try again when it turns idle (this method replaces the timer either way)
            self.timer[i] = self.kernel.schedule(idle, self._access, i)
            return
        start = self._ifs_end(i, idle) if self.eifs[i] else idle + self.difs_s
        if start < now:
            start = now
        self._count_down(i, start)

    def _count_down(self, i: int, start: float) -> None:
        """Count node ``i``'s remaining backoff slots from ``start`` (s) on an idle medium;
        the frame (if any) goes when they are counted, unless the medium turns busy first."""
        self.count_start[i] = start
        tx_at = start + self.slots[i] * self.slot_s
        self.tx_at[i] = tx_at
        self.counting[i] = True
        self.timer[i] = self.kernel.schedule(tx_at, self._backoff_done, i)

    def _backoff_done(self, i: int) -> None:
        self.timer[i] = None
        self.counting[i] = False
        self.slots[i] = 0
        if self.frame[i] is not None and self.waiting[i] is None:
            self._send(i)

    def _freeze(self, i: int, t: float) -> None:
        """The medium turned busy at ``t`` for counting node ``i``: keep the slots not yet
        counted and wait for the medium again."""
        if self.tx_at[i] <= t + _EPS_S:
            return  # its count ends in this very slot: it transmits too
        timer = self.timer[i]
        assert timer is not None  # a counting node has its count's end scheduled
        timer.cancel()
        self.timer[i] = None
        elapsed = t - self.count_start[i]
        if elapsed > 0:
            counted = int(elapsed / self.slot_s + 1e-6)
            self.slots[i] = max(self.slots[i] - counted, 0)
        self.counting[i] = False
        self._access(i)

    def _freeze_all(self, nodes: list[int], t: float) -> None:
        counting = self.counting
        for j in nodes:
            if counting[j]:
                self._freeze(j, t)

    # ------------------------------------------------------------------ frames out
    def _send(self, i: int) -> None:
        """Channel access won: start the frame exchange of node ``i``'s frame."""
        frame = self.frame[i]
        assert frame is not None  # node i has a frame in service
        now = self.kernel.now
        self.after_cts[i] = False
        if frame.attempts == 0:
            if self.queue_lifetime_s is not None and self._expired(frame, now):
                fresh = self._expire_and_pull(i, now)
                if fresh is None:
                    return
                frame = fresh
            self._count_first_transmission(frame, now)
        if frame.next_hop == BROADCAST:
            self.metrics.frames_on_air += 1
            air = self.mpdu_airtime_s(frame.ip_bytes, self.basic_rate)
            mpdu = Mpdu(MPDU_DATA, frame, i, BROADCAST, 0.0, self.seq[i])
            self._on_air(i, now + air, self.basic_rate, mpdu)
            return
        if self.use_rts[i]:
            data_s = self.mpdu_airtime_s(frame.ip_bytes, self.data_rate)
            duration = 3.0 * self.sifs_s + self.cts_s + data_s + self.ack_s
            mpdu = Mpdu(MPDU_RTS, None, i, frame.next_hop, duration, self.seq[i])
            self.counters["rts_sent"] += 1
            self._on_air(i, now + self.rts_s, self.basic_rate, mpdu)
            return
        self._send_data(i)

    def _expired(self, frame: Frame, now: float) -> bool:
        """Whether ``frame`` has outstayed the queue lifetime at ``now`` (ns-3: its expiry
        instant, queued + MaxDelay, is not after now)."""
        lifetime = self.queue_lifetime_s
        assert lifetime is not None  # only asked with a lifetime set
        return frame.queued_s is not None and frame.queued_s + lifetime <= now

    def _expire_and_pull(self, i: int, now: float) -> Frame | None:
        """Node ``i`` won channel access for an expired frame: discard it and the expired
        frames queued behind it; returns the first one that has not expired, now in
        service (None: the queue ran empty, and a post-backoff is drawn)."""
        node = self.nodes[i]
        frame = self.frame[i]
        while frame is not None and self._expired(frame, now):
            self.frame[i] = None
            self.counters["frames_expired"] += 1
            if self.queue_expiry_feedback and frame.next_hop != BROADCAST:
                node.link_failed(frame, now)
            else:
                node.frame_expired(frame, now)
            self._pulling = True
            node.transmit_done(now)  # the node hands over its next frame, if any
            self._pulling = False
            frame = self.frame[i]
        if frame is None:
            self._draw_backoff(i)
            self._access(i)
        return frame

    def _send_data(self, i: int) -> None:
        frame = self.frame[i]
        assert frame is not None  # node i has a frame in service
        now = self.kernel.now
        self.metrics.frames_on_air += 1
        air = self.mpdu_airtime_s(frame.ip_bytes, self.data_rate)
        mpdu = Mpdu(MPDU_DATA, frame, i, frame.next_hop, self.sifs_s + self.ack_s, self.seq[i])
        self._on_air(i, now + air, self.data_rate, mpdu)

    def _count_first_transmission(self, frame: Frame, now: float) -> None:
        """Metrics and pcap of an IP datagram's first transmission (as the ideal MAC)."""
        metrics = self.metrics
        if frame.kind == DATA:
            packet = frame.packet
            assert packet is not None  # a data frame carries its datagram
            if packet.src == frame.sender:
                metrics.first_transmission(packet.uid, now)
            metrics.data_tx += 1
        elif frame.kind == CONTROL:  # ARP packets are counted by the ARP layer
            metrics.control_tx += 1
            metrics.control_bytes += frame.ip_bytes
        if self.pcap is not None:
            self.pcap.record(now, frame)

    def _on_air(self, i: int, t_end: float, rate_bps: float, mpdu: Mpdu) -> Signal:
        now = self.kernel.now
        sig, busy = self.phy.start(i, now, t_end, rate_bps, mpdu)
        self.kernel.schedule(t_end, self._signal_end, sig)
        self._freeze_all(busy, now)
        if mpdu.kind == MPDU_DATA and mpdu.dst != BROADCAST or mpdu.kind == MPDU_RTS:
            self._await_response(i, t_end + self.response_timeout_s, self._response_timeout)
        return sig

    def _await_response(
        self, i: int, at_s: float, on_timeout: Callable[[tuple[int, int]], None]
    ) -> None:
        """Node ``i`` now waits for the ACK or CTS of the frame it sends; ``on_timeout``
        gets ``(i, token)`` at ``at_s`` and acts only if this wait is still the current
        one (its token)."""
        self._token += 1
        token = self._token
        self.waiting[i] = token
        self.response[i] = None
        self.kernel.schedule(at_s, on_timeout, (i, token))

    def _on_air_delayed(self, i: int, t_end: float, rate_bps: float, mpdu: Mpdu) -> Signal:
        """:meth:`_on_air` with propagation delay: the receivers' side at their own
        instants (:meth:`_arrivals`, :meth:`_departures`)."""
        now = self.kernel.now
        sig, delays = self.phy.start_delayed(i, now, t_end, rate_bps, mpdu)
        if self.counting[i]:
            self._freeze(i, now)  # its own transmission makes its medium busy
        kernel = self.kernel
        flight = _Flight(sig, delays, kernel.stamp(), kernel.stamp())
        if delays:
            kernel.schedule_stamped(now + delays[0], flight.arrival_stamp, self._arrivals, flight)
        kernel.schedule_stamped(t_end, flight.departure_stamp, self._departures, flight)
        kind = mpdu.kind
        if kind == MPDU_DATA and mpdu.dst != BROADCAST or kind == MPDU_RTS:
            self._await_response(i, t_end + self.response_timeout_s, self._response_timeout_delayed)
        elif kind == MPDU_ACK or kind == MPDU_CTS:
            self.response_flight[mpdu.dst] = flight
        return sig

    def _response_timeout_delayed(self, args: tuple[int, int]) -> None:
        """:meth:`_response_timeout` with propagation delay: the response must also have
        reached ``i`` in time for its PHY-RXSTART (arrival + PLCP) to fall within
        ACKTimeout, i.e. by SIFS + slot after the frame's end: a round trip longer than the
        slot is a failure."""
        i, token = args
        if self.waiting[i] != token:
            return
        sig = self.response[i]
        if sig is not None and self.phy.lock[i] == sig.serial:
            flight = self.response_flight[i]
            assert flight is not None and flight.sig is sig  # set with the response
            arrival = sig.t_start + flight.delays[cast(list[int], sig.receivers).index(i)]
            if arrival <= self.kernel.now - self.plcp_s + _EPS_S:
                return  # decided at its end
        self._failed(i)

    def _arrivals(self, flight: _Flight) -> None:
        """The frame reaches its receivers, nearest first, each at start + d/c."""
        kernel = self.kernel
        sig, delays = flight.sig, flight.delays
        t_start, t_end = sig.t_start, sig.t_end
        receivers, counting = sig.receivers, self.counting
        k = flight.arrived
        n = len(delays)
        stamp = flight.arrival_stamp
        if k == 0 and n > 1 and kernel.advance(t_start + delays[-1], stamp):
            # nothing else happens until the last arrival: the receivers' states are
            # independent, so one pass updates them all, each with its own instants
            for j in self.phy.arrive_all(sig, delays):
                r = receivers[j]
                if counting[r]:
                    self._freeze(r, t_start + delays[j])
            return
        while True:
            now = kernel.now
            if self.phy.arrive(sig, k, now, t_end + delays[k]):
                r = receivers[k]
                if counting[r]:
                    self._freeze(r, now)
            k += 1
            if k == n:
                return
            at = t_start + delays[k]
            if not kernel.advance(at, stamp):  # another event comes first: resume after it
                flight.arrived = k
                kernel.schedule_stamped(at, stamp, self._arrivals, flight)
                return

    def _departures(self, flight: _Flight) -> None:
        """The frame ends: at the sender (t_end), then at each receiver at end + d/c."""
        kernel = self.kernel
        sig, delays = flight.sig, flight.delays
        mpdu = cast(Mpdu, sig.info)  # this MAC puts only Mpdus on its PHY
        stamp = flight.departure_stamp
        k = flight.left
        if k < 0:  # the sender's own end
            if mpdu.kind == MPDU_DATA and mpdu.dst == BROADCAST:
                self._done(mpdu.src, kernel.now)
            k = 0
            if not delays:
                return
            at = sig.t_end + delays[0]
            if not kernel.advance(at, stamp):
                flight.left = 0
                kernel.schedule_stamped(at, stamp, self._departures, flight)
                return
        n = len(delays)
        while True:
            self._departure(sig, mpdu, k)
            k += 1
            if k == n:
                return
            at = sig.t_end + delays[k]
            if not kernel.advance(at, stamp):
                flight.left = k
                kernel.schedule_stamped(at, stamp, self._departures, flight)
                return

    def _departure(self, sig: Signal, mpdu: Mpdu, k: int) -> None:
        """:meth:`_signal_end` at the frame's ``k``-th receiver alone, at end + d/c."""
        decoded, errored = self.phy.leave(sig, k)
        r = sig.receivers[k]
        now = self.kernel.now
        dst = mpdu.dst
        if errored:
            self.counters["receptions_errored"] += 1
            self.metrics.collisions += 1
            self.eifs[r] = True
            self.eifs_end[r] = now + self.eifs_s
            if self.counting[r]:
                self._freeze(r, now)  # the IFS changed
        elif decoded:
            self.eifs[r] = False
            if mpdu.duration_s > 0.0 and r != dst:
                nav_end = now + mpdu.duration_s
                if self.nav_until[r] < nav_end:
                    self.nav_until[r] = nav_end
            if self.counting[r]:
                self._freeze(r, now)
        if dst == BROADCAST:
            if decoded:
                assert mpdu.frame is not None  # a data MPDU carries its frame
                self.metrics.receptions += 1
                self.nodes[r].receive(mpdu.frame, now, sig.t_start)
        elif r == dst:
            self._at_addressee(sig, mpdu, decoded, now)

    def _at_addressee(self, sig: Signal, mpdu: Mpdu, decoded: bool, now: float) -> None:
        """The end of unicast ``sig`` at its addressee ``mpdu.dst``, which ``decoded`` it
        or not: a DATA frame is delivered and acknowledged, an RTS answered with a CTS
        unless the NAV forbids it, and an awaited ACK or CTS ends the exchange."""
        dst = mpdu.dst
        kind = mpdu.kind
        if kind == MPDU_DATA:
            if decoded:
                self._deliver_unicast(mpdu, sig.t_start)
                self.kernel.schedule(
                    now + self.sifs_s, self._respond, (dst, MPDU_ACK, mpdu.src, 0.0)
                )
            return
        if kind == MPDU_RTS:
            if decoded and self.nav_until[dst] <= now + _EPS_S:
                duration = mpdu.duration_s - self.sifs_s - self.cts_s
                self.kernel.schedule(
                    now + self.sifs_s, self._respond, (dst, MPDU_CTS, mpdu.src, duration)
                )
            return
        # ACK or CTS: is its addressee waiting for this one?
        if self.waiting[dst] is None or self.response[dst] is not sig:
            return
        if not decoded:
            self._failed(dst)
        elif kind == MPDU_ACK:
            self._succeeded(dst)
        else:
            self.waiting[dst] = None
            self.short_retries[dst] = 0  # the RTS got through
            self.kernel.schedule(now + self.sifs_s, self._data_after_cts, dst)

    def _respond(self, args: tuple[int, int, int, float]) -> None:
        """Send an ACK or CTS SIFS after the frame it answers, whatever the medium state."""
        i, kind, to, duration = args
        now = self.kernel.now
        if kind == MPDU_ACK:
            self.counters["acks_sent"] += 1
            air = self.ack_s
        else:
            self.counters["cts_sent"] += 1
            air = self.cts_s
        rate = self.ack_rate if kind == MPDU_ACK else self.cts_rate
        sig = self._on_air(i, now + air, rate, Mpdu(kind, None, i, to, duration, 0))
        self.response[to] = sig

    # ------------------------------------------------------------------ end of a frame
    def _signal_end(self, sig: Signal) -> None:
        decoded, errored = self.phy.end(sig)
        mpdu = cast(Mpdu, sig.info)  # this MAC puts only Mpdus on its PHY
        now = self.kernel.now
        eifs, counting = self.eifs, self.counting
        # one pass per list: _freeze(r) reads and changes only node r's state, so freezing
        # r right after r's own EIFS/NAV update is the same as updating all first
        if errored:
            self.counters["receptions_errored"] += len(errored)
            self.metrics.collisions += len(errored)
            eifs_end = now + self.eifs_s
            for r in errored:
                eifs[r] = True
                self.eifs_end[r] = eifs_end
                if counting[r]:
                    # the IFS changed: count again from the current medium state
                    self._freeze(r, now)
        dst = mpdu.dst
        if decoded:
            if mpdu.duration_s > 0.0:
                nav_until = self.nav_until
                nav_end = now + mpdu.duration_s
                for r in decoded:
                    eifs[r] = False
                    if r != dst and nav_until[r] < nav_end:
                        nav_until[r] = nav_end
                    if counting[r]:
                        self._freeze(r, now)
            else:
                for r in decoded:
                    eifs[r] = False
                    if counting[r]:
                        self._freeze(r, now)
        if dst == BROADCAST:  # (only DATA is broadcast)
            if decoded:
                assert mpdu.frame is not None  # a data MPDU carries its frame
                self._deliver_broadcast(mpdu.frame, decoded, sig.t_start)
            self._done(mpdu.src, now)
            return
        self._at_addressee(sig, mpdu, dst in decoded, now)

    def _data_after_cts(self, i: int) -> None:
        self.after_cts[i] = True
        self._send_data(i)

    def _response_timeout(self, args: tuple[int, int]) -> None:
        """ACKTimeout/CTSTimeout: no response has started to arrive at ``i``: failure.
        A response ``i`` is decoding decides at its end instead."""
        i, token = args
        if self.waiting[i] != token:
            return
        sig = self.response[i]
        if sig is not None and self.phy.lock[i] == sig.serial:
            return
        self._failed(i)

    # ------------------------------------------------------------------ outcomes
    def _deliver_broadcast(self, frame: Frame, decoded: list[int], t_tx: float) -> None:
        self.metrics.receptions += len(decoded)
        now = self.kernel.now
        nodes = self.nodes
        if frame.kind == CONTROL:
            # one immutable event serves every receiver (what each node's receive() would
            # build and hand its router; as the ideal MAC)
            assert frame.payload is not None  # a control frame carries its message
            event = ControlReceived(frame.payload, frame.sender, frame.ttl)
            handlers = self._handlers
            for r in decoded:
                actions = handlers[r](now, event)
                if actions:
                    nodes[r].dispatch(actions, now)
            return
        for r in decoded:
            nodes[r].receive(frame, now, t_tx)

    def _deliver_unicast(self, mpdu: Mpdu, t_tx: float) -> None:
        seen = self.last_seq[mpdu.dst]
        if seen.get(mpdu.src) == mpdu.seq:
            self.counters["duplicates_discarded"] += 1
            return
        seen[mpdu.src] = mpdu.seq
        self.metrics.receptions += 1
        assert mpdu.frame is not None  # a data MPDU carries its frame
        self.nodes[mpdu.dst].receive(mpdu.frame, self.kernel.now, t_tx)

    def _succeeded(self, i: int) -> None:
        self.cw[i] = self.cw_min
        self._done(i, self.kernel.now)

    def _failed(self, i: int) -> None:
        """The attempt failed (no or corrupted CTS/ACK): retry or give up."""
        self.waiting[i] = None
        self.response[i] = None
        frame = self.frame[i]
        assert frame is not None  # node i has a frame in service
        self.metrics.unicast_failed_attempts += 1
        if self.after_cts[i]:
            self.long_retries[i] += 1
            exhausted = self.long_retries[i] >= self.long_limit
        else:
            self.short_retries[i] += 1
            exhausted = self.short_retries[i] >= self.short_limit
        if exhausted:
            self.metrics.link_failures += 1
            self.cw[i] = self.cw_min
            now = self.kernel.now
            self._done(i, now, failed=frame)
            return
        self.cw[i] = min(2 * self.cw[i] + 1, self.cw_max)
        frame.attempts += 1
        self._draw_backoff(i)
        self._access(i)

    def _done(self, i: int, now: float, failed: Frame | None = None) -> None:
        """The frame of node ``i`` is finished: post-backoff, then the next frame."""
        self.waiting[i] = None
        self.response[i] = None
        self.frame[i] = None
        self._draw_backoff(i)
        self._access(i)
        node = self.nodes[i]
        if failed is not None:
            node.link_failed(failed, now)
        node.transmit_done(now)
