"""Threshold reception: the channel decides each reception on its own; overlap loses.

Who receives is decided once per transmission, at its start, for all candidate receivers at
once (vectorised distances and channel draws). With the collision model on, a receiver that
is already receiving or is itself transmitting when a frame starts loses both overlapping
frames (a frame interferes only where it could have been decoded). :class:`RangeCarrierSense`
is the carrier sense of the ``csma`` MAC: busy while another node within a fixed range is on
the air.
"""

from __future__ import annotations

import numpy as np

from ugvnet.netsim.channel import Channel
from ugvnet.netsim.frame import Frame
from ugvnet.netsim.metrics import MetricsCollector
from ugvnet.netsim.topology import PositionTable


class Transmission:
    """One attempt of one frame on the air and its fate at each receiver in reach.

    ``receivers``/``distances`` are arrays (broadcasts, or any frame with the collision
    model); ``ok`` marks receptions not spoilt by collisions (None without the model). A
    unicast without the collision model keeps ``receivers`` None and ``distances`` the
    distance to the next hop if it receives the frame, else None.
    """

    __slots__ = ("frame", "receivers", "distances", "ok", "t_start", "t_end")

    def __init__(
        self,
        frame: Frame,
        receivers: np.ndarray | None,
        distances: np.ndarray | float | None,
        ok: np.ndarray | None,
        t_start: float,
        t_end: float,
    ) -> None:
        self.frame = frame
        self.receivers = receivers
        self.distances = distances
        self.ok = ok
        self.t_start = t_start
        self.t_end = t_end


class ThresholdPhy:
    """Reception decisions of the threshold PHY, with optional collision bookkeeping.

    ``rng`` supplies the channel draws (one per candidate receiver, in node order); each
    reception lost to overlap is counted in ``metrics.collisions``.
    """

    def __init__(
        self,
        topology: PositionTable,
        channel: Channel,
        rng: np.random.Generator,
        collisions: bool,
        metrics: MetricsCollector,
    ) -> None:
        self.topology = topology
        self.channel = channel
        self.rng = rng
        self.collisions_on = collisions
        self.reach_m = channel.candidate_radius_m
        self._unit_disk = not channel.random
        self.metrics = metrics
        n = topology.n_nodes
        if collisions:
            self._rx_until = np.full(n, -np.inf)
            self._tx_until = np.full(n, -np.inf)
            self._rx_last: list[Transmission | None] = [None] * n

    def start(self, frame: Frame, broadcast: bool, t: float, t_end: float) -> Transmission:
        """Decide the receptions of ``frame`` sent from ``t`` to ``t_end``."""
        sender = frame.sender
        topo = self.topology
        if broadcast or self.collisions_on:
            receivers, dist = topo.in_reach(sender, t, self.reach_m)
            if not self._unit_disk and receivers.size:
                keep = self.channel.receive_mask(dist, self.rng)
                receivers, dist = receivers[keep], dist[keep]
            if self.collisions_on:
                tx = Transmission(frame, receivers, dist, np.ones(receivers.size, bool), t, t_end)
                self._interfere(tx, sender)
                return tx
            return Transmission(frame, receivers, dist, None, t, t_end)
        # unicast without collisions: only the next hop matters, no arrays needed
        d = topo.distance(sender, frame.next_hop, t)
        if self._unit_disk:
            got = d <= self.reach_m
        else:
            got = bool(self.channel.receive_mask(np.array([d]), self.rng)[0])
        return Transmission(frame, None, d if got else None, None, t, t_end)

    def _interfere(self, tx: Transmission, sender: int) -> None:
        """Collision bookkeeping at the start of ``tx`` (collision model on)."""
        t = tx.t_start
        rx = tx.receivers
        assert rx is not None and tx.ok is not None  # the collision model keeps arrays
        rx_until = self._rx_until
        # the sender stops hearing whatever it was receiving (half duplex)
        if rx_until[sender] > t:
            self._spoil(self._rx_last[sender], sender)
        if rx.size:
            busy = (rx_until[rx] > t) | (self._tx_until[rx] > t)
            if busy.any():
                tx.ok &= ~busy
                self.metrics.collisions += int(busy.sum())
                for r in rx[busy & (rx_until[rx] > t)].tolist():
                    self._spoil(self._rx_last[r], r)
            rx_until[rx] = np.maximum(rx_until[rx], tx.t_end)
            last = self._rx_last
            for r in rx.tolist():
                last[r] = tx
        self._tx_until[sender] = tx.t_end

    def _spoil(self, other: Transmission | None, node: int) -> None:
        if other is None:
            return
        receivers, ok = other.receivers, other.ok
        assert receivers is not None and ok is not None  # the collision model keeps arrays
        i = int(np.searchsorted(receivers, node))
        if i < receivers.size and receivers[i] == node and ok[i]:
            ok[i] = False
            self.metrics.collisions += 1


class RangeCarrierSense:
    """Carrier sense within ``range_m``: busy while another node in range is on the air,
    a transmission being sensed one ``slot_s`` after it starts (802.11's slot covers CCA,
    turnaround and propagation, so two senders whose backoffs end in the same slot
    collide)."""

    def __init__(self, topology: PositionTable, range_m: float, slot_s: float) -> None:
        n = topology.n_nodes
        self.topology = topology
        self.range_m = range_m
        self.slot_s = slot_s
        # the last transmission of each node on the air: start and end times (s)
        self._air_start = np.full(n, -np.inf)
        self._air_end = np.full(n, -np.inf)
        # slack against rounding when comparing instants built from whole slots
        self._eps_s = 1e-9

    def on_air(self, node: int, t_start: float, busy_until: float) -> None:
        """``node`` occupies the medium from ``t_start`` to ``busy_until``."""
        self._air_start[node] = t_start
        self._air_end[node] = busy_until

    def sensed(self, node: int, t: float, since: float) -> tuple[float, float] | None:
        """Transmissions of other nodes within range of ``node`` that were on the air at
        some time in ``[since, t]`` and sensable by ``t`` (started at least one slot
        before): ``(earliest start, latest end)`` or None.

        Only nodes whose last transmission ends after ``since`` are candidates (one
        vectorised comparison over nodes); distances are computed for those few only.
        """
        cand = np.flatnonzero(self._air_end > since)
        if cand.size == 0:
            return None
        topo = self.topology
        reach = self.range_m
        sensable_from = t + self._eps_s - self.slot_s
        starts = self._air_start
        onset, until = np.inf, -np.inf
        for other in cand.tolist():
            start = float(starts[other])
            if other != node and start <= sensable_from and topo.distance(node, other, t) <= reach:
                onset = min(onset, start)
                until = max(until, float(self._air_end[other]))
        return None if until == -np.inf else (onset, until)
