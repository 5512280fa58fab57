"""Interference PHY: summed powers, SINR over the whole frame, preamble detection, capture,
CCA and half duplex (used by the ``dcf`` MAC).

Powers are in mW inside, dBm/dB at the interface (:class:`~ugvnet.netsim.config.PhyConfig`).

Received power
    Unit disk: the transmit power within ``range_m``, nothing beyond (as ns-3's
    ``RangePropagationLossModel``). Rician: log-distance path loss with one Rician power gain
    ``g`` per (frame, receiver), the link budget shifted so that the fade-free power at
    ``range_m`` is ``power_at_range_dbm``:
    :math:`P(d) = P_R - 10\\,n\\,\\log_{10}(d/R) + 10\\log_{10} g`; frames arriving weaker
    than ``interference_floor_db`` below the noise when fade-free are left out.

Interference
    Every node keeps the sum :math:`I` of the powers of all frames on the air that reach it,
    decodable or not. While a node decodes a frame of power :math:`S`, its SINR is
    :math:`S / (N + I - S)`. The SINR only drops when another frame starts, so checking it
    when the frame is locked and at every later start gives its minimum over the whole
    frame exactly; the frame is decoded iff that minimum is at least the rate's
    ``decode_sinr_db`` (:meth:`SinrPhy.sinr_ok` is the rule).

Preamble detection and capture (the rule the tests check)
    A node that is neither transmitting nor decoding locks onto a starting frame iff its
    power is at least ``preamble_min_dbm`` and its SINR at that instant is at least
    ``preamble_detect_sinr_db``. A node that is decoding ignores later frames (they only add
    interference), unless ``capture_margin_db`` is set and the new frame is at least that
    much stronger than the locked one and detectable: then the node drops the locked frame
    and locks onto the new one. Default: no capture, as ns-3 without a frame-capture model.

    Preamble detection window (``preamble_window_s`` W > 0, ns-3: 4 us): the detection of
    a locked frame is decided anew whenever another frame arrives less than W after it,
    as ns-3 decides at the end of the window for the strongest frame that arrived in it,
    against all of them: the node switches to the new frame if it is stronger and
    detectable, else it drops the locked frame if that one's SINR is now below
    ``preamble_detect_sinr_db`` (no reception, so no EIFS: the frames that collide in one
    slot leave no node decoding, where W = 0 leaves the first of them locked and ending in
    error). A dropped frame keeps the medium busy until it ends if it made it busy.
    Frames that end within the window are not taken out of the decision.

CCA
    A frame makes the medium busy at a node until the frame ends if the node detected its
    preamble with power at least ``cca_preamble_dbm`` or if the frame's power alone is at
    least ``cca_ed_dbm`` (energy detection; sub-threshold frames are not summed for CCA).
    The sender is busy with its own frame.

Propagation delay
    Neglected by default (< 1 us at 250 m): every receiver sees a frame from its start to
    its end, and :meth:`SinrPhy.start` / :meth:`SinrPhy.end` update all receivers at once.
    With ``propagation_speed_mps`` set, receiver ``r`` at distance ``d`` (at the frame's
    start) sees it from ``t_start + d/c`` to ``t_end + d/c``: :meth:`SinrPhy.start_delayed`
    does the sender's part and returns the receivers in order of arrival with their delays;
    the MAC then calls :meth:`SinrPhy.arrive` and :meth:`SinrPhy.leave` for each receiver
    at its own instants, so every rule above (power sums, locks, capture, CCA, half
    duplex) is applied at the instant the frame reaches (leaves) that receiver. Each
    receiver's state changes at its own instant, so this mode uses the loop bookkeeping.

Half duplex
    A node that starts to transmit abandons the frame it was decoding; a transmitting node
    locks onto nothing (the frames still add to its interference sum).

Bookkeeping (cost only; all three give the same bits)
    A frame's start and end update every receiver's state with the same operations in the
    same order, either vectorised over the receivers (numpy arrays), or in one plain-Python
    pass (lists), or, on the Rician channel, "hybrid": the power sums and frame counts of
    all receivers vectorised, the lock and CCA rules in Python at the few receivers they can
    change (those decoding, and those getting the frame at least at the preamble minimum or
    the energy-detection threshold). A numpy call costs about 0.2-1 us whatever its size,
    so the vectorised form (some 80 calls per frame) pays off only for many receivers: the
    unit disk reaches only the nodes within range (about ten at 125 nodes in 2000 m x
    1500 m), all of them getting the frame strongly. The Rician channel counts powers down
    to the interference floor (about 1.3 km: ~117 of those 125 nodes), most of them only
    adding interference: the loop does each of those in a few dozen bytecodes, the hybrid
    does them all in about 25 numpy calls at the frame's start and 20 at its end, and
    leaves the ~20 others (at 100 nodes: ~12 decoding, ~9 getting the frame strongly) to
    Python.
    The default ``"auto"`` picks, from the mean number of nodes a node reaches at t = 0,
    the vectorised form on the unit disk from :data:`VECTOR_MIN_RECEIVERS` on and the
    hybrid on the Rician channel from :data:`HYBRID_MIN_RECEIVERS` on, else the loop.
    The compensated sums of the array forms use :func:`_rounding_error`, which gives the
    scalar code's bits without its branch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, cast

import numpy as np

from ugvnet.netsim.channel import Channel, RicianChannel, UnitDiskChannel
from ugvnet.netsim.config import DSSS_RATES_BPS, PhyConfig
from ugvnet.netsim.topology import PositionTable

#: How the per-receiver bookkeeping of a frame runs (:class:`SinrPhy`).
Bookkeeping = Literal["auto", "loop", "vector", "hybrid"]

#: With ``bookkeeping="auto"`` on the unit disk the vectorised bookkeeping is used from this
#: many nodes reached per frame on (mean at t = 0); below it the plain-Python loop is cheaper
#: (``python benchmarks/bench_netsim.py --bookkeeping``: with every receiver decoding, the
#: two cost the same per frame at about 90-100 receivers).
VECTOR_MIN_RECEIVERS = 150

#: With ``bookkeeping="auto"`` on the Rician channel the hybrid bookkeeping is used from this
#: many nodes reached per frame on (mean at t = 0), the loop below. The PHY's CPU per frame,
#: a whole run's calls replayed under each (``python benchmarks/bench_netsim.py
#: --bookkeeping --nodes 50 75 100 125 200 --duration 20 --repeat 2``, Rician, ``aodv``),
#: loop / hybrid / vectorised: 50 nodes (~40 reached) 33 / 41 / 58 us; 75 (~60) 42 / 45 /
#: 58; 100 (~79) 53 / 49 / 79; 125 (~98) 55 / 49 / 68; 200 (~165) 77 / 57 / 68. The
#: vectorised form, which also runs the lock and CCA rules at every receiver, costs more
#: than the hybrid at each of these, so ``"auto"`` does not pick it on this channel.
HYBRID_MIN_RECEIVERS = 75

#: A per-node bookkeeping array: a numpy array (vectorised bookkeeping; some under the
#: hybrid one) or a list (loop).
PerNode = Any

#: Thermal noise over the 22 MHz DSSS channel with a 7 dB noise figure, dBm (ns-3 default).
THERMAL_NOISE_DBM = -174.0 + 10.0 * math.log10(22e6) + 7.0


def dbm_to_mw(dbm: float) -> float:
    """dBm (or dB) -> mW (or a linear ratio)."""
    return 10.0 ** (dbm / 10.0)


def noise_dbm(config: PhyConfig) -> float:
    """The noise floor in dBm: ``config.noise_dbm``, else :data:`THERMAL_NOISE_DBM`."""
    return THERMAL_NOISE_DBM if config.noise_dbm is None else config.noise_dbm


@dataclass(slots=True, eq=False)
class Signal:
    """One frame on the air as the PHY sees it.

    ``receivers`` are the nodes it reaches (increasing order), ``power_mw`` their received
    powers (mW, same order): lists under the loop bookkeeping, arrays under the vectorised
    and hybrid ones (:class:`SinrPhy`); ``info`` is the MAC's description of the frame
    (opaque here); ``lockers`` the receivers that locked onto it when it started (increasing
    order; loop and hybrid bookkeeping), the only nodes that can still be decoding it when
    it ends. With
    propagation delay (:meth:`SinrPhy.start_delayed`) ``receivers`` are in order of
    arrival instead, lists.
    """

    serial: int
    sender: int
    t_start: float
    t_end: float
    rate_bps: float
    receivers: list[int] | np.ndarray
    power_mw: list[float] | np.ndarray
    info: object
    lockers: list[int] = field(default_factory=list)


def _rounding_error(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The rounding error ``(a + b) - s`` of each ``s = a + b`` (exact; Knuth's TwoSum).

    Bit for bit what :meth:`SinrPhy._add_power` adds to the compensation: its two branches
    (Dekker's Fast2Sum, the larger magnitude first) also give the exact error, which is
    representable, so the three agree; and where the sum is exact all three give +0.0
    (tests/netsim/test_sinr_bookkeeping.py checks this on edge cases). Five array
    operations instead of a branch per element."""
    b_part = s - a
    return (a - (s - b_part)) + (b - b_part)


class SinrPhy:
    """Reception state of every node under the interference model (module docstring)."""

    def __init__(
        self,
        topology: PositionTable,
        channel: Channel,
        config: PhyConfig,
        rng: np.random.Generator,
        bookkeeping: Bookkeeping = "auto",
        propagation_speed_mps: float | None = None,
    ) -> None:
        n = topology.n_nodes
        #: s per m of propagation (None: propagation delay neglected, module docstring)
        self.s_per_m = None if propagation_speed_mps is None else 1.0 / propagation_speed_mps
        self.topology = topology
        self.channel = channel
        self.rng = rng
        self.rician = isinstance(channel, RicianChannel)
        self.range_m = channel.range_m
        self.noise_mw = dbm_to_mw(noise_dbm(config))
        self.threshold = {
            rate: dbm_to_mw(db)
            for rate, db in zip(DSSS_RATES_BPS, config.decode_sinr_db, strict=True)
        }
        self.preamble_sinr = dbm_to_mw(config.preamble_detect_sinr_db)
        self.preamble_min_mw = dbm_to_mw(config.preamble_min_dbm)
        self.cca_pd_mw = dbm_to_mw(config.cca_preamble_dbm)
        self.cca_ed_mw = dbm_to_mw(config.cca_ed_dbm)
        self.capture = (
            None if config.capture_margin_db is None else dbm_to_mw(config.capture_margin_db)
        )
        self.window_s = config.preamble_window_s
        if isinstance(channel, RicianChannel):
            self.exponent = channel.path_loss_exponent
            self.power_at_range_mw = dbm_to_mw(config.power_at_range_dbm)
        else:
            # any other channel is taken as a unit disk: a fixed power within range
            self.tx_power_mw = dbm_to_mw(cast(UnitDiskChannel, channel).tx_power_dbm)
        #: below both the preamble minimum and energy detection a frame can neither lock a
        #: free node nor turn it busy (mW)
        self.weak_mw = min(self.preamble_min_mw, self.cca_ed_mw)
        self.reach_m = self.search_radius_m(channel, config)
        if bookkeeping == "auto" and (self.s_per_m is not None or self.window_s > 0.0):
            # propagation delay: one receiver at a time, for which the loop is the cheaper
            # form; the detection window is written for the loop only
            bookkeeping = "loop"
        if bookkeeping in ("vector", "hybrid") and self.window_s > 0.0:
            raise ValueError("the preamble detection window needs the loop bookkeeping")
        if bookkeeping == "auto":
            reached = self._mean_reached(topology)
            if self.rician:
                bookkeeping = "hybrid" if reached >= HYBRID_MIN_RECEIVERS else "loop"
            else:
                bookkeeping = "vector" if reached >= VECTOR_MIN_RECEIVERS else "loop"
        if bookkeeping == "hybrid" and not self.rician:
            raise ValueError("the hybrid bookkeeping is for the Rician channel only")
        self.bookkeeping = bookkeeping
        self.vectorised = bookkeeping == "vector"
        self.hybrid = bookkeeping == "hybrid"
        # per node: summed incoming power (mW), kept with Neumaier compensation because a
        # frame leaving the air is subtracted: a strong near frame would otherwise leave a
        # rounding residue larger than the noise floor (a few 1e-4 dB of error) behind it;
        # the number of frames it hears; the frame it decodes (serial, -1 none), its power,
        # threshold and whether it is still decodable; the end of its own transmission and
        # of the medium busy by CCA (s). numpy arrays for the vectorised bookkeeping, lists
        # (cheap to read and write one entry at a time) for the loop.
        if self.vectorised:
            self.power_mw: PerNode = np.zeros(n)
            self.power_comp_mw: PerNode = np.zeros(n)
            self.n_signals: PerNode = np.zeros(n, dtype=np.int64)
            self.lock: PerNode = np.full(n, -1, dtype=np.int64)
            self.lock_mw: PerNode = np.zeros(n)
            self.lock_thr: PerNode = np.zeros(n)
            self.lock_ok: PerNode = np.zeros(n, dtype=bool)
            self.tx_until: PerNode = np.full(n, -np.inf)
            self.cca_until: PerNode = np.full(n, -np.inf)
        elif self.hybrid:
            # what every receiver of a frame updates (power sums, frame counts) and what
            # picks the few receivers that need more (whether a node is decoding) as arrays;
            # what only those few read and write, as lists (read one entry at a time)
            self.power_mw = np.zeros(n)
            self.power_comp_mw = np.zeros(n)
            self.n_signals = np.zeros(n, dtype=np.int64)
            self.lock = np.full(n, -1, dtype=np.int64)
            self.lock_mw = [0.0] * n
            self.lock_thr = [0.0] * n
            self.lock_ok = [False] * n
            self.tx_until = [-math.inf] * n
            self.cca_until = [-math.inf] * n
        else:
            self.power_mw = [0.0] * n
            self.power_comp_mw = [0.0] * n
            self.n_signals = [0] * n
            self.lock = [-1] * n
            self.lock_mw = [0.0] * n
            self.lock_thr = [0.0] * n
            self.lock_ok = [False] * n
            self.tx_until = [-math.inf] * n
            self.cca_until = [-math.inf] * n
        # when the locked frame arrived (s); read by the loop's rules only (the detection
        # window), which propagation delay also uses under any bookkeeping
        self.lock_at = [0.0] * n
        self._serial = 0
        #: receptions lost to interference, half duplex or capture (counted once each)
        self.lost = 0

    def _mean_reached(self, topology: PositionTable) -> float:
        """Mean number of other nodes within :attr:`reach_m` of a node at t = 0."""
        n = topology.n_nodes
        return sum(topology.in_reach(i, 0.0, self.reach_m)[0].size for i in range(n)) / n

    @staticmethod
    def search_radius_m(channel: Channel, config: PhyConfig) -> float:
        """The distance (m) up to which a frame's power counts, for neighbour search."""
        if not isinstance(channel, RicianChannel):
            return channel.range_m
        floor_db = config.power_at_range_dbm - noise_dbm(config) + config.interference_floor_db
        reach = channel.range_m * 10.0 ** (max(floor_db, 0.0) / (10.0 * channel.path_loss_exponent))
        return max(reach, channel.candidate_radius_m)

    def sinr_ok(self, signal_mw: float, total_mw: float, rate_bps: float) -> bool:
        """The decoding rule at one instant: ``S / (N + I - S) >= threshold(rate)``."""
        return signal_mw >= self.threshold[rate_bps] * (self.noise_mw + total_mw - signal_mw)

    # ------------------------------------------------------------------ start of a frame
    def start(
        self, sender: int, t: float, t_end: float, rate_bps: float, info: object
    ) -> tuple[Signal, list[int]]:
        """Put a frame on the air; return it and the nodes whose medium it makes busy
        (the sender last, the others in increasing order)."""
        if not self.rician and not self.vectorised:
            # unit disk, loop bookkeeping: only the receivers, as a list
            return self._start_unit_disk(sender, t, t_end, rate_bps, info)
        rx, dist = self.topology.in_reach(sender, t, self.reach_m)
        p: np.ndarray | None = None  # unit disk: the transmit power at every receiver
        if self.rician:
            p = self._rician_power_mw(dist)  # (``in_reach`` returns a new array)
        self._sender_starts(sender, t_end)
        if self.hybrid:
            assert p is not None  # the hybrid bookkeeping is for the Rician channel only
            sig = Signal(self._serial, sender, t, t_end, rate_bps, rx, p, info)
            busy = self._arrive_hybrid(sig, rx, p) if rx.size else []
        elif self.vectorised:
            if p is None:
                p = np.full(rx.size, self.tx_power_mw)
            sig = Signal(self._serial, sender, t, t_end, rate_bps, rx, p, info)
            busy = self._arrive_vector(sig) if rx.size else []
        else:
            power = [self.tx_power_mw] * rx.size if p is None else p.tolist()
            sig = Signal(self._serial, sender, t, t_end, rate_bps, rx.tolist(), power, info)
            busy = self._arrive_loop(sig, sig.receivers, sig.power_mw, t, t_end) if rx.size else []
        busy.append(sender)
        return sig, busy

    def _rician_power_mw(self, dist: np.ndarray) -> np.ndarray:
        """Received power (mW) at receivers ``dist`` m away, one fading draw each:
        P_R * g * (max(d, 1e-9) / R) ** -n, in place in ``dist`` (which it overwrites) and
        in the new array of gains."""
        gain = cast(RicianChannel, self.channel).fading_gain(self.rng, dist.size)
        ratio = np.maximum(dist, 1e-9, out=dist)
        ratio /= self.range_m
        gain *= self.power_at_range_mw
        gain *= ratio ** (-self.exponent)
        return gain

    def _sender_starts(self, sender: int, t_end: float) -> None:
        """A new frame's serial (``_serial``), and half duplex: the sender abandons what it
        was decoding and transmits until ``t_end`` (s)."""
        self._serial += 1
        lock = self.lock
        if lock[sender] >= 0:
            lock[sender] = -1
            self.lost += 1
        self.tx_until[sender] = t_end

    def _start_unit_disk(
        self, sender: int, t: float, t_end: float, rate_bps: float, info: object
    ) -> tuple[Signal, list[int]]:
        """:meth:`start` on the unit disk under the loop bookkeeping (the same steps)."""
        rx = self.topology.nodes_in_reach(sender, t, self.reach_m)
        self._sender_starts(sender, t_end)
        sig = Signal(
            self._serial, sender, t, t_end, rate_bps, rx, [self.tx_power_mw] * len(rx), info
        )
        busy = self._arrive_loop(sig, rx, sig.power_mw, t, t_end) if rx else []
        busy.append(sender)
        return sig, busy

    def _arrive_loop(
        self,
        sig: Signal,
        receivers: list[int] | np.ndarray,
        powers: list[float] | np.ndarray,
        t: float,
        t_end: float,
    ) -> list[int]:
        """:meth:`start`'s bookkeeping at ``receivers`` (powers ``powers``, mW), which the
        frame reaches at ``t`` and leaves at ``t_end`` (s), one pass per receiver in plain
        Python; returns the receivers whose medium turns busy (in the order given).

        The same operations as :meth:`_arrive_vector`, written out for speed: the
        compensated sum of :meth:`_add_power` inline (``abs(old) >= pr`` as two comparisons,
        ``pr`` being positive), and a receiver that is not decoding and gets the frame below
        both the preamble minimum and the energy-detection threshold (most receivers on the
        Rician channel) leaves the pass after its power sum: it can neither lock onto the
        frame nor turn busy."""
        serial = sig.serial
        power_mw, power_comp_mw = self.power_mw, self.power_comp_mw
        lock, lock_mw, lock_thr, lock_ok = self.lock, self.lock_mw, self.lock_thr, self.lock_ok
        n_signals, tx_until, cca_until = self.n_signals, self.tx_until, self.cca_until
        noise = self.noise_mw
        thr = self.threshold[sig.rate_bps]
        preamble_min, preamble_sinr = self.preamble_min_mw, self.preamble_sinr
        cca_pd, cca_ed = self.cca_pd_mw, self.cca_ed_mw
        capture = self.capture
        window, lock_at = self.window_s, self.lock_at
        weak_mw = self.weak_mw  # below both: cannot lock, cannot turn busy
        busy: list[int] = []
        lockers = sig.lockers
        for r, pr in zip(receivers, powers, strict=True):
            old = power_mw[r]
            new = old + pr
            if old >= pr or -old >= pr:
                comp = power_comp_mw[r] + ((old - new) + pr)
            else:
                comp = power_comp_mw[r] + ((pr - new) + old)
            power_mw[r] = new
            power_comp_mw[r] = comp
            n_signals[r] += 1
            if lock[r] < 0:
                if pr < weak_mw:
                    continue  # no detection, no energy detection: nothing else changes
                total = new + comp
                new_lock = (
                    tx_until[r] <= t
                    and pr >= preamble_min
                    and pr >= preamble_sinr * (noise + total - pr)
                )
            else:
                total = new + comp
                held = lock_mw[r]
                # a frame being decoded fails once its SINR drops below its threshold
                if lock_ok[r] and held < lock_thr[r] * (noise + total - held):
                    lock_ok[r] = False
                if t < lock_at[r] + window:
                    # within the locked frame's detection window: the stronger one if it is
                    # detectable, else the locked one only while it still is
                    new_lock = (
                        pr > held
                        and pr >= preamble_min
                        and pr >= preamble_sinr * (noise + total - pr)
                    )
                    if new_lock:
                        self.lost += 1
                    elif held < preamble_sinr * (noise + total - held):
                        lock[r] = -1
                        self.lost += 1
                else:
                    # capture: a detectable frame stronger by the margin replaces the lock
                    new_lock = (
                        capture is not None
                        and pr >= capture * held
                        and pr >= preamble_min
                        and pr >= preamble_sinr * (noise + total - pr)
                    )
                    if new_lock and lock_ok[r]:
                        self.lost += 1
            if new_lock:
                lock[r] = serial
                lock_at[r] = t
                lock_mw[r] = pr
                lock_thr[r] = thr
                lock_ok[r] = pr >= thr * (noise + total - pr)
                lockers.append(r)
                if pr < cca_pd and pr < cca_ed:
                    continue  # CCA by preamble detection: busy from cca_pd on
            elif pr < cca_ed:
                continue  # CCA by energy detection only
            if cca_until[r] < t_end:
                cca_until[r] = t_end
            busy.append(r)
        return busy

    def _arrive_vector(self, sig: Signal) -> list[int]:
        """:meth:`_arrive_loop` vectorised over the receivers (the same operations)."""
        rx = cast(np.ndarray, sig.receivers)
        p = cast(np.ndarray, sig.power_mw)
        t = sig.t_start
        total = self._add_power_many(rx, p)
        self.n_signals[rx] += 1
        noise = self.noise_mw
        locked = self.lock[rx] >= 0
        lock_mw = self.lock_mw[rx]
        failing = (
            locked & self.lock_ok[rx] & (lock_mw < self.lock_thr[rx] * (noise + total - lock_mw))
        )
        if failing.any():
            self.lock_ok[rx[failing]] = False
        detect = (p >= self.preamble_min_mw) & (p >= self.preamble_sinr * (noise + total - p))
        free = ~locked & (self.tx_until[rx] <= t)
        if self.capture is not None:
            captured = locked & detect & (p >= self.capture * lock_mw)
            if captured.any():
                self.lost += int(np.count_nonzero(self.lock_ok[rx[captured]]))
                free |= captured
        new = free & detect
        if new.any():
            r = rx[new]
            pn = p[new]
            thr = self.threshold[sig.rate_bps]
            self.lock[r] = sig.serial
            self.lock_mw[r] = pn
            self.lock_thr[r] = thr
            self.lock_ok[r] = pn >= thr * (noise + total[new] - pn)
        busy_rx = rx[(new & (p >= self.cca_pd_mw)) | (p >= self.cca_ed_mw)]
        if busy_rx.size:
            self.cca_until[busy_rx] = np.maximum(self.cca_until[busy_rx], sig.t_end)
        return busy_rx.tolist()

    def _arrive_hybrid(self, sig: Signal, rx: np.ndarray, p: np.ndarray) -> list[int]:
        """:meth:`_arrive_loop` at receivers ``rx`` (powers ``p``, mW; Rician channel): the
        power sums and frame counts of all of them vectorised, then the lock and CCA rules
        in Python at the few that can lock onto the frame, turn busy or lose their lock
        (those decoding, and those getting the frame at least at the preamble minimum or
        the energy-detection threshold), in the order of ``rx``."""
        power_mw, power_comp_mw = self.power_mw, self.power_comp_mw
        old = power_mw[rx]
        new = old + p
        comp = power_comp_mw[rx]
        comp += _rounding_error(old, p, new)
        power_mw[rx] = new
        power_comp_mw[rx] = comp
        self.n_signals[rx] += 1
        pick = p >= self.weak_mw
        pick |= self.lock[rx] >= 0
        receivers = rx[pick].tolist()
        if not receivers:
            return []
        new += comp  # the totals
        return self._lock_and_cca(
            sig, receivers, p[pick].tolist(), new[pick].tolist(), sig.t_start, sig.t_end
        )

    def _lock_and_cca(
        self,
        sig: Signal,
        receivers: list[int],
        powers: list[float],
        totals: list[float],
        t: float,
        t_end: float,
    ) -> list[int]:
        """The lock and CCA rules of :meth:`_arrive_loop` at ``receivers`` (the frame's
        powers ``powers`` and their summed powers ``totals`` including it, mW), which the
        frame reaches at ``t`` and leaves at ``t_end`` (s); returns those whose medium turns
        busy (in the order given). The loop keeps its copy of these lines inline (no call
        per receiver); tests/netsim/test_sinr_bookkeeping.py checks that the two agree. The
        loop's copy also applies the preamble detection window, which is why a window
        forces the loop bookkeeping."""
        serial = sig.serial
        lock, lock_mw, lock_thr, lock_ok = self.lock, self.lock_mw, self.lock_thr, self.lock_ok
        tx_until, cca_until = self.tx_until, self.cca_until
        noise = self.noise_mw
        thr = self.threshold[sig.rate_bps]
        preamble_min, preamble_sinr = self.preamble_min_mw, self.preamble_sinr
        cca_pd, cca_ed = self.cca_pd_mw, self.cca_ed_mw
        capture = self.capture
        busy: list[int] = []
        lockers = sig.lockers
        for r, pr, total in zip(receivers, powers, totals, strict=True):
            if lock[r] < 0:
                new_lock = (
                    tx_until[r] <= t
                    and pr >= preamble_min
                    and pr >= preamble_sinr * (noise + total - pr)
                )
            else:
                held = lock_mw[r]
                # a frame being decoded fails once its SINR drops below its threshold
                if lock_ok[r] and held < lock_thr[r] * (noise + total - held):
                    lock_ok[r] = False
                # capture: a detectable frame stronger by the margin replaces the lock
                new_lock = (
                    capture is not None
                    and pr >= capture * held
                    and pr >= preamble_min
                    and pr >= preamble_sinr * (noise + total - pr)
                )
                if new_lock and lock_ok[r]:
                    self.lost += 1
            if new_lock:
                lock[r] = serial
                lock_mw[r] = pr
                lock_thr[r] = thr
                lock_ok[r] = pr >= thr * (noise + total - pr)
                lockers.append(r)
                if pr < cca_pd and pr < cca_ed:
                    continue  # CCA by preamble detection: busy from cca_pd on
            elif pr < cca_ed:
                continue  # CCA by energy detection only
            if cca_until[r] < t_end:
                cca_until[r] = t_end
            busy.append(r)
        return busy

    def _add_power(self, r: int, delta_mw: float) -> float:
        """Add ``delta_mw`` to node ``r``'s power sum (Neumaier's compensated summation);
        return its new total (mW)."""
        old = self.power_mw[r]
        new = old + delta_mw
        if abs(old) >= abs(delta_mw):
            comp = self.power_comp_mw[r] + ((old - new) + delta_mw)
        else:
            comp = self.power_comp_mw[r] + ((delta_mw - new) + old)
        self.power_mw[r] = new
        self.power_comp_mw[r] = comp
        return new + comp

    def _add_power_many(self, rx: np.ndarray, delta_mw: np.ndarray) -> np.ndarray:
        """:meth:`_add_power` for nodes ``rx`` at once."""
        old = self.power_mw[rx]
        new = old + delta_mw
        comp = self.power_comp_mw[rx] + _rounding_error(old, delta_mw, new)
        self.power_mw[rx] = new
        self.power_comp_mw[rx] = comp
        return new + comp

    # ------------------------------------------------------------------ end of a frame
    def end(self, sig: Signal) -> tuple[list[int], list[int]]:
        """The frame ``sig`` leaves the air: ``(decoded, errored)`` nodes in increasing
        order — nodes that decoded it, and nodes that had locked onto it and lost it to
        interference."""
        if self.hybrid:
            decoded, errored = self._leave_hybrid(sig)
        elif self.vectorised:
            decoded, errored = self._leave_vector(sig)
        else:
            decoded, errored = self._leave_loop(sig, sig.receivers, sig.power_mw, sig.lockers)
        self.lost += len(errored)
        return decoded, errored

    def _leave_loop(
        self,
        sig: Signal,
        receivers: list[int] | np.ndarray,
        powers: list[float] | np.ndarray,
        lockers: list[int] | np.ndarray,
    ) -> tuple[list[int], list[int]]:
        """:meth:`end`'s bookkeeping at ``receivers`` (powers ``powers``, mW); of
        ``lockers`` (receivers that may be decoding the frame), those that decoded it and
        those that lost it."""
        # _add_power(r, -pr) inline: with delta = -pr, ``abs(old) >= abs(delta)`` is
        # ``old >= pr or -old >= pr`` (pr > 0)
        power_mw, power_comp_mw = self.power_mw, self.power_comp_mw
        n_signals = self.n_signals
        for r, pr in zip(receivers, powers, strict=True):
            left = n_signals[r] - 1
            n_signals[r] = left
            if left == 0:
                # a node with no frame left hears nothing: clear what rounding left
                power_mw[r] = 0.0
                power_comp_mw[r] = 0.0
            else:
                old = power_mw[r]
                new = old - pr
                if old >= pr or -old >= pr:
                    power_comp_mw[r] += (old - new) - pr
                else:
                    power_comp_mw[r] += (-pr - new) + old
                power_mw[r] = new
        return self._release(sig, lockers)

    def _release(self, sig: Signal, lockers: list[int] | np.ndarray) -> tuple[list[int], list[int]]:
        """The frame ``sig`` ends: of ``lockers``, those still decoding it stop, split into
        those that decoded it and those that lost it (in the order given)."""
        # only a node that locked onto the frame at its start can be decoding it now (it may
        # have dropped it since: half duplex, capture)
        decoded: list[int] = []
        errored: list[int] = []
        lock, lock_ok = self.lock, self.lock_ok
        serial = sig.serial
        for r in lockers:
            if lock[r] == serial:
                lock[r] = -1
                if lock_ok[r]:
                    decoded.append(r)
                else:
                    errored.append(r)
        return decoded, errored

    def _leave_vector(self, sig: Signal) -> tuple[list[int], list[int]]:
        rx = cast(np.ndarray, sig.receivers)
        if rx.size == 0:
            return [], []
        left = self.n_signals[rx] - 1
        self.n_signals[rx] = left
        self._add_power_many(rx, -cast(np.ndarray, sig.power_mw))
        silent = rx[left == 0]
        self.power_mw[silent] = 0.0
        self.power_comp_mw[silent] = 0.0
        mine = self.lock[rx] == sig.serial
        if not mine.any():
            return [], []
        ok = self.lock_ok[rx]
        decoded = rx[mine & ok]
        errored = rx[mine & ~ok]
        self.lock[rx[mine]] = -1
        return decoded.tolist(), errored.tolist()

    def _leave_hybrid(self, sig: Signal) -> tuple[list[int], list[int]]:
        """:meth:`_leave_loop` with the power sums and frame counts vectorised (Rician
        channel; the lockers, a few, in Python)."""
        rx = cast(np.ndarray, sig.receivers)
        if rx.size == 0:
            return [], []
        n_signals, power_mw, power_comp_mw = self.n_signals, self.power_mw, self.power_comp_mw
        left = n_signals[rx]
        left -= 1
        n_signals[rx] = left
        minus_p = -cast(np.ndarray, sig.power_mw)
        old = power_mw[rx]
        new = old + minus_p
        comp = power_comp_mw[rx]
        comp += _rounding_error(old, minus_p, new)
        silent = left == 0
        # a node with no frame left hears nothing: clear what rounding left
        new[silent] = 0.0
        comp[silent] = 0.0
        power_mw[rx] = new
        power_comp_mw[rx] = comp
        return self._release(sig, sig.lockers)

    # ------------------------------------------------------------------ propagation delay
    def start_delayed(
        self, sender: int, t: float, t_end: float, rate_bps: float, info: object
    ) -> tuple[Signal, list[float]]:
        """:meth:`start` with propagation delay, the sender's part only (half duplex, its
        own transmission): return the frame, its receivers in order of arrival (nearest
        first; equal distances in increasing node order) and each one's delay d/c (s, same
        order). The MAC then calls :meth:`arrive` and :meth:`leave` for each receiver."""
        s_per_m = self.s_per_m
        assert s_per_m is not None  # built with propagation_speed_mps
        rx, dist = self.topology.in_reach(sender, t, self.reach_m)
        order = np.argsort(dist, kind="stable")
        rx = rx[order]
        dist = dist[order]
        delays = (dist * s_per_m).tolist()
        if self.rician:
            power = self._rician_power_mw(dist).tolist()  # (``dist`` is a new array)
        else:
            power = [self.tx_power_mw] * rx.size
        self._sender_starts(sender, t_end)
        sig = Signal(self._serial, sender, t, t_end, rate_bps, rx.tolist(), power, info)
        return sig, delays

    def arrive(self, sig: Signal, k: int, t: float, t_end: float) -> bool:
        """The frame of :meth:`start_delayed` reaches its ``k``-th receiver at ``t`` and
        will leave it at ``t_end`` (s): the rules of :meth:`start` at that receiver; True
        if its medium turns busy."""
        return bool(
            self._arrive_loop(sig, sig.receivers[k : k + 1], sig.power_mw[k : k + 1], t, t_end)
        )

    def arrive_all(self, sig: Signal, delays: list[float]) -> list[int]:
        """:meth:`arrive` at every receiver of the frame, for a caller that knows nothing
        else happens before the last arrival (then no receiver's transmission starts or
        ends in between, and each receiver's state is its own); returns the positions (in
        ``sig.receivers``) of the receivers whose medium turns busy."""
        receivers = sig.receivers
        t_end = sig.t_end
        busy = self._arrive_loop(sig, receivers, sig.power_mw, sig.t_start + delays[-1], t_end)
        # the loop set the busy receivers' CCA to at least t_end: make it t_end + d/c each
        cca_until = self.cca_until
        out: list[int] = []
        j = 0
        for r in busy:
            while receivers[j] != r:
                j += 1
            leaves = t_end + delays[j]
            if cca_until[r] < leaves:
                cca_until[r] = leaves
            out.append(j)
        return out

    def leave(self, sig: Signal, k: int) -> tuple[bool, bool]:
        """The frame leaves its ``k``-th receiver: ``(decoded, errored)`` there, as
        :meth:`end`. (:meth:`_leave_loop`'s operations for one receiver, written out: this
        runs once per receiver and frame.)"""
        r = sig.receivers[k]
        pr = sig.power_mw[k]
        left = self.n_signals[r] - 1
        self.n_signals[r] = left
        if left == 0:
            self.power_mw[r] = 0.0
            self.power_comp_mw[r] = 0.0
        else:
            power_mw = self.power_mw
            old = power_mw[r]
            new = old - pr
            if old >= pr or -old >= pr:
                self.power_comp_mw[r] += (old - new) - pr
            else:
                self.power_comp_mw[r] += (-pr - new) + old
            power_mw[r] = new
        lock = self.lock
        if lock[r] != sig.serial:
            return False, False
        lock[r] = -1
        if self.lock_ok[r]:
            return True, False
        self.lost += 1
        return False, True

    def medium_free_at(self, node: int) -> float:
        """When the medium last turned (or will turn) idle at ``node`` by CCA (s)."""
        a = self.cca_until[node]
        b = self.tx_until[node]
        return a if a > b else b
