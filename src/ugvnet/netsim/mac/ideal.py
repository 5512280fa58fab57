"""The ``ideal`` MAC: constant access delay, no contention, retries after a lost unicast.

A deliberately simple 802.11b-like link layer (docs/netsim.md lists what 802.11 DCF does
that it does not): each node sends the frames of its FIFO queue one after another, with no
carrier sense and no contention between nodes, never RTS/CTS. A frame of ``b`` IP bytes
occupies ``access_delay + preamble + 8 (b + MAC overhead) / rate`` seconds on the air; a
unicast additionally waits ``ack_s`` for the ACK (which is not a frame). Receptions come
from the :class:`~ugvnet.netsim.phy.threshold.ThresholdPhy` (optionally with its collision
model); receivers see the frame at ``t_end + d / c``.

A unicast that is not received (out of range, faded, collided) is retried up to
``unicast_retries`` times, after the ACK timeout and a random binary exponential backoff
(as DCF does after a failure); then the sender's router gets
:class:`~ugvnet.routing.base.LinkFailure`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ugvnet.netsim.channel import Channel
from ugvnet.netsim.config import LinkConfig
from ugvnet.netsim.frame import CONTROL, DATA, Frame, FrameRecorder, FrameSink
from ugvnet.netsim.kernel import Kernel
from ugvnet.netsim.metrics import MetricsCollector
from ugvnet.netsim.phy.threshold import ThresholdPhy, Transmission
from ugvnet.netsim.topology import PositionTable
from ugvnet.routing.base import BROADCAST, ControlReceived


class IdealMac:
    """The shared medium and every node's link layer under the ``ideal`` model."""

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
        self.kernel = kernel
        self.topology = topology
        self.channel = channel
        self.rng = rng
        self.metrics = metrics
        self.pcap = pcap
        self.phy = ThresholdPhy(topology, channel, rng, link.collisions, metrics)
        self.nodes: Sequence[FrameSink] = []
        self._handlers: list = []
        self.inv_c = 1.0 / propagation_speed_mps
        self.fixed_s = link.access_delay_s + link.phy_preamble_s
        self.s_per_byte = 8.0 / link.data_rate_bps
        self.mac_overhead_bytes = link.mac_overhead_bytes
        self.ack_s = link.ack_s
        self.retries = link.unicast_retries
        self.slot_s = link.slot_s
        self.cw_min = link.cw_min
        self.cw_max = link.cw_max

    @staticmethod
    def search_radius_m(link: LinkConfig, channel: Channel) -> float:
        """Farthest distance (m) at which this MAC needs to find other nodes."""
        return channel.candidate_radius_m

    def attach(self, nodes: Sequence[FrameSink]) -> None:
        """Connect the node drivers (index = node address)."""
        self.nodes = nodes
        self._handlers = [node.router.handle for node in nodes]

    def stats(self) -> dict[str, int]:
        """No counters beyond the common link metrics."""
        return {}

    def airtime_s(self, ip_bytes: int) -> float:
        """Seconds a frame of ``ip_bytes`` IP bytes occupies the medium (no ACK)."""
        return self.fixed_s + (ip_bytes + self.mac_overhead_bytes) * self.s_per_byte

    # ------------------------------------------------------------------ transmit
    def transmit(self, frame: Frame, t: float) -> None:
        """Start one attempt of ``frame`` from its sender at time ``t`` (>= kernel.now)."""
        t_end = t + self.fixed_s + (frame.ip_bytes + self.mac_overhead_bytes) * self.s_per_byte
        self._on_air(frame, t, t_end)

    def _on_air(self, frame: Frame, t: float, t_end: float) -> None:
        """Put one attempt of ``frame`` on the air from ``t`` to ``t_end``."""
        sender = frame.sender
        metrics = self.metrics
        if frame.attempts == 0:
            if frame.kind == DATA:
                packet = frame.packet
                assert packet is not None  # a data frame carries its datagram
                if packet.src == sender:
                    metrics.first_transmission(packet.uid, t)
                metrics.data_tx += 1
            elif frame.kind == CONTROL:  # ARP packets are counted by the ARP layer
                metrics.control_tx += 1
                metrics.control_bytes += frame.ip_bytes
            if self.pcap is not None:
                self.pcap.record(t, frame)
        metrics.frames_on_air += 1
        tx = self.phy.start(frame, frame.next_hop == BROADCAST, t, t_end)
        self.kernel.schedule(t_end, self._end, tx)

    # ------------------------------------------------------------------ end of air time
    def _end(self, tx: Transmission) -> None:
        frame = tx.frame
        t_end = tx.t_end
        nodes = self.nodes
        sender = frame.sender
        inv_c = self.inv_c
        if frame.next_hop == BROADCAST:
            receivers, distances = tx.receivers, tx.distances
            # a broadcast always has arrays (Transmission)
            assert receivers is not None and isinstance(distances, np.ndarray)
            if tx.ok is None:
                rx, dist = receivers, distances
            else:
                rx, dist = receivers[tx.ok], distances[tx.ok]
            n_rx = rx.size
            if n_rx:
                self.metrics.receptions += n_rx
                if n_rx > 1:
                    order = dist.argsort(kind="stable")  # (np.argsort adds a wrapper call)
                    rx, dist = rx[order], dist[order]
                if frame.kind == CONTROL:
                    # one immutable event serves every receiver of the broadcast
                    assert frame.payload is not None  # a control frame carries its message
                    event = ControlReceived(frame.payload, sender, frame.ttl)
                    handlers = self._handlers
                    for r, d in zip(rx.tolist(), dist.tolist(), strict=True):
                        t_rx = t_end + d * inv_c
                        actions = handlers[r](t_rx, event)
                        if actions:
                            nodes[r].dispatch(actions, t_rx)
                else:
                    for r, d in zip(rx.tolist(), dist.tolist(), strict=True):
                        nodes[r].receive(frame, t_end + d * inv_c, tx.t_start)
            nodes[sender].transmit_done(t_end)
            return
        dest = frame.next_hop
        got = False
        if tx.receivers is None:  # unicast, no collision model
            if tx.distances is not None:
                got, d = True, tx.distances
        elif tx.receivers.size:
            hit = tx.receivers == dest
            if hit.any():
                # receiver arrays on a unicast: the collision model is on (Transmission)
                assert tx.ok is not None and isinstance(tx.distances, np.ndarray)
                i = int(np.argmax(hit))
                got = bool(tx.ok[i])
                d = float(tx.distances[i])
        t_done = t_end + self.ack_s
        if got:
            self.metrics.receptions += 1
            nodes[dest].receive(frame, t_end + d * inv_c, tx.t_start)
            nodes[sender].transmit_done(t_done)
            return
        self.metrics.unicast_failed_attempts += 1
        if frame.attempts < self.retries:
            frame.attempts += 1
            self._retry(frame, t_done)
            return
        self.metrics.link_failures += 1
        nodes[sender].link_failed(frame, t_done)
        nodes[sender].transmit_done(t_done)

    def _retry(self, frame: Frame, t_done: float) -> None:
        """Send the next attempt of ``frame`` after a failed one ending at ``t_done``.

        DCF-like binary exponential backoff, so that two senders whose frames collided do
        not retry in lockstep forever (there is no carrier sense to separate them).
        """
        cw = min((self.cw_min + 1) * (1 << frame.attempts) - 1, self.cw_max)
        backoff = int(self.rng.integers(0, cw + 1)) * self.slot_s if cw > 0 else 0.0
        self.transmit(frame, t_done + backoff)
