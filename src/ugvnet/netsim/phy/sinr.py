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

CCA
    A frame makes the medium busy at a node until the frame ends if the node detected its
    preamble with power at least ``cca_preamble_dbm`` or if the frame's power alone is at
    least ``cca_ed_dbm`` (energy detection; sub-threshold frames are not summed for CCA).
    The sender is busy with its own frame. Propagation delay (< 1 us at 250 m) is neglected:
    every receiver sees a frame from its start to its end.

Half duplex
    A node that starts to transmit abandons the frame it was decoding; a transmitting node
    locks onto nothing (the frames still add to its interference sum).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from ugvnet.netsim.channel import Channel, RicianChannel, UnitDiskChannel
from ugvnet.netsim.config import DSSS_RATES_BPS, PhyConfig
from ugvnet.netsim.topology import PositionTable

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
    powers; ``info`` is the MAC's description of the frame (opaque here).
    """

    serial: int
    sender: int
    t_start: float
    t_end: float
    rate_bps: float
    receivers: np.ndarray
    power_mw: np.ndarray
    info: object


class SinrPhy:
    """Reception state of every node under the interference model (module docstring)."""

    def __init__(
        self,
        topology: PositionTable,
        channel: Channel,
        config: PhyConfig,
        rng: np.random.Generator,
    ) -> None:
        n = topology.n_nodes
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
        if isinstance(channel, RicianChannel):
            self.exponent = channel.path_loss_exponent
            self.power_at_range_mw = dbm_to_mw(config.power_at_range_dbm)
        else:
            # any other channel is taken as a unit disk: a fixed power within range
            self.tx_power_mw = dbm_to_mw(cast(UnitDiskChannel, channel).tx_power_dbm)
        self.reach_m = self.search_radius_m(channel, config)
        # per node: summed incoming power (mW), kept with Neumaier compensation because a
        # frame leaving the air is subtracted: a strong near frame would otherwise leave a
        # rounding residue larger than the noise floor (a few 1e-4 dB of error) behind it
        self.power_mw = np.zeros(n)
        self.power_comp_mw = np.zeros(n)
        self.n_signals = np.zeros(n, dtype=np.int64)
        # per node: the frame it decodes (serial, -1 none), its power, threshold, still ok
        self.lock = np.full(n, -1, dtype=np.int64)
        self.lock_mw = np.zeros(n)
        self.lock_thr = np.zeros(n)
        self.lock_ok = np.zeros(n, dtype=bool)
        # per node: end of its own transmission and of the medium busy by CCA (s)
        self.tx_until = np.full(n, -np.inf)
        self.cca_until = np.full(n, -np.inf)
        self._serial = 0
        #: receptions lost to interference, half duplex or capture (counted once each)
        self.lost = 0

    @staticmethod
    def search_radius_m(channel: Channel, config: PhyConfig) -> float:
        """The distance (m) up to which a frame's power counts, for neighbour search."""
        if not isinstance(channel, RicianChannel):
            return channel.range_m
        floor_db = config.power_at_range_dbm - noise_dbm(config) + config.interference_floor_db
        reach = channel.range_m * 10.0 ** (max(floor_db, 0.0) / (10.0 * channel.path_loss_exponent))
        return max(reach, channel.candidate_radius_m)

    def _add_power(self, rx: np.ndarray, delta_mw: np.ndarray) -> np.ndarray:
        """Add ``delta_mw`` to the power sums of nodes ``rx`` (Neumaier's compensated
        summation); return their new totals (mW)."""
        old = self.power_mw[rx]
        new = old + delta_mw
        lost = np.where(
            np.abs(old) >= np.abs(delta_mw), (old - new) + delta_mw, (delta_mw - new) + old
        )
        comp = self.power_comp_mw[rx] + lost
        self.power_mw[rx] = new
        self.power_comp_mw[rx] = comp
        return new + comp

    def sinr_ok(self, signal_mw: float, total_mw: float, rate_bps: float) -> bool:
        """The decoding rule at one instant: ``S / (N + I - S) >= threshold(rate)``."""
        return signal_mw >= self.threshold[rate_bps] * (self.noise_mw + total_mw - signal_mw)

    # ------------------------------------------------------------------ start of a frame
    def start(
        self, sender: int, t: float, t_end: float, rate_bps: float, info: object
    ) -> tuple[Signal, np.ndarray]:
        """Put a frame on the air; return it and the nodes whose medium it makes busy
        (the sender included)."""
        rx, dist = self.topology.in_reach(sender, t, self.reach_m)
        if self.rician:
            gain = cast(RicianChannel, self.channel).fading_gain(self.rng, rx.size)
            ratio = np.maximum(dist, 1e-9) / self.range_m
            p = self.power_at_range_mw * gain * ratio ** (-self.exponent)
        else:
            p = np.full(rx.size, self.tx_power_mw)
        self._serial += 1
        sig = Signal(self._serial, sender, t, t_end, rate_bps, rx, p, info)
        # half duplex: the sender abandons what it was decoding
        if self.lock[sender] >= 0:
            self.lock[sender] = -1
            self.lost += 1
        self.tx_until[sender] = t_end
        if rx.size == 0:
            return sig, np.array([sender])
        total = self._add_power(rx, p)
        self.n_signals[rx] += 1
        noise = self.noise_mw
        locked = self.lock[rx] >= 0
        lock_mw = self.lock_mw[rx]
        # a frame being decoded fails once its SINR drops below its rate's threshold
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
            thr = self.threshold[rate_bps]
            self.lock[r] = sig.serial
            self.lock_mw[r] = pn
            self.lock_thr[r] = thr
            self.lock_ok[r] = pn >= thr * (noise + total[new] - pn)
        busy = (new & (p >= self.cca_pd_mw)) | (p >= self.cca_ed_mw)
        busy_rx = rx[busy]
        if busy_rx.size:
            self.cca_until[busy_rx] = np.maximum(self.cca_until[busy_rx], t_end)
        return sig, np.append(busy_rx, sender)

    # ------------------------------------------------------------------ end of a frame
    def end(self, sig: Signal) -> tuple[np.ndarray, np.ndarray]:
        """The frame ``sig`` leaves the air: ``(decoded, errored)`` node arrays — nodes that
        decoded it, and nodes that had locked onto it and lost it to interference."""
        rx = sig.receivers
        if rx.size == 0:
            return rx, rx
        left = self.n_signals[rx] - 1
        self.n_signals[rx] = left
        self._add_power(rx, -sig.power_mw)
        # a node with no frame left hears nothing: clear what rounding left
        silent = rx[left == 0]
        self.power_mw[silent] = 0.0
        self.power_comp_mw[silent] = 0.0
        mine = self.lock[rx] == sig.serial
        if not mine.any():
            return rx[:0], rx[:0]
        ok = self.lock_ok[rx]
        decoded = rx[mine & ok]
        errored = rx[mine & ~ok]
        self.lock[rx[mine]] = -1
        self.lost += errored.size
        return decoded, errored

    def medium_free_at(self, node: int) -> float:
        """When the medium last turned (or will turn) idle at ``node`` by CCA (s)."""
        a = self.cca_until[node]
        b = self.tx_until[node]
        return a if a > b else b
