"""The ``csma`` MAC: the ``ideal`` link layer with carrier sense and DCF-like backoff.

Every attempt goes through a simplified 802.11 DCF access first (:class:`_Access`): the
sender senses the medium (:class:`~ugvnet.netsim.phy.threshold.RangeCarrierSense`: busy
while another node within ``carrier_sense_range_m`` is on the air, a unicast until its ACK
is done), defers until it is idle, then waits DIFS + ``U{0..CW}`` slots, freezing the
remaining backoff whenever the medium turns busy. The frame then occupies only
``preamble + 8 (b + overhead) / rate`` on the air (the access delay is modelled, not a
constant). Backoffs come from a generator spawned from the channel generator, whose own
draws are therefore unchanged. For the standard's DCF (ACK frames, EIFS, NAV, SINR) use
the ``dcf`` MAC.
"""

from __future__ import annotations

import numpy as np

from ugvnet.netsim.channel import Channel
from ugvnet.netsim.config import LinkConfig
from ugvnet.netsim.frame import Frame, FrameRecorder
from ugvnet.netsim.kernel import Kernel
from ugvnet.netsim.mac.backoff import BackoffDraws
from ugvnet.netsim.mac.ideal import IdealMac
from ugvnet.netsim.metrics import MetricsCollector
from ugvnet.netsim.phy.threshold import RangeCarrierSense
from ugvnet.netsim.topology import PositionTable
from ugvnet.routing.base import BROADCAST


class CsmaMac(IdealMac):
    """:class:`IdealMac` whose attempts contend for the medium first."""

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
        super().__init__(kernel, topology, channel, link, rng, metrics, propagation_speed_mps, pcap)
        self.difs_s = link.difs_s
        cs_range_m = (
            link.carrier_sense_range_m
            if link.carrier_sense_range_m is not None
            else max(2.0 * channel.range_m, channel.candidate_radius_m)
        )
        self.sense = RangeCarrierSense(topology, cs_range_m, link.slot_s)
        self.air_fixed_s = link.phy_preamble_s  # DIFS and backoff are simulated, not a mean
        # own stream for backoffs: spawning does not advance the channel generator's state
        self.backoff = BackoffDraws(self.rng.spawn(1)[0])

    def transmit(self, frame: Frame, t: float) -> None:
        """Contend for the medium for the current attempt of ``frame`` from ``t``."""
        self._contend(frame, t)

    def _retry(self, frame: Frame, t_done: float) -> None:
        """The retry contends again, with the doubled window."""
        self._contend(frame, t_done)

    def _contend(self, frame: Frame, t: float) -> None:
        """Begin DCF access for the current attempt of ``frame`` at ``t``: draw its backoff
        from ``U{0..CW}``, CW = min((cw_min + 1) 2^attempts - 1, cw_max), then sense."""
        cw = min((self.cw_min + 1) * (1 << frame.attempts) - 1, self.cw_max)
        slots = self.backoff.draw(cw)
        access = _Access(frame, slots)
        if t > self.kernel.now:
            self.kernel.schedule(t, self._sense, access)
        else:
            self._sense(access)

    def _sense(self, access: _Access) -> None:
        """Carrier sense now: defer to the end of what is on the air, else start the
        DIFS + remaining-backoff wait."""
        now = self.kernel.now
        busy = self.sense.sensed(access.frame.sender, now, now)
        if busy is not None:
            self.kernel.schedule(busy[1], self._sense, access)
            return
        access.wait_start = now
        self.kernel.schedule(
            now + self.difs_s + access.slots * self.slot_s, self._try_start, access
        )

    def _try_start(self, access: _Access) -> None:
        """End of the DIFS + backoff wait: transmit if the medium stayed idle, else freeze
        the backoff slots still to count and defer again."""
        now = self.kernel.now
        frame = access.frame
        busy = self.sense.sensed(frame.sender, now, access.wait_start)
        if busy is None:
            t_end = (
                now
                + self.air_fixed_s
                + (frame.ip_bytes + self.mac_overhead_bytes) * self.s_per_byte
            )
            # a unicast keeps the medium busy through SIFS + ACK as well (the ACK itself is
            # not simulated as a frame; sensing it around the sender stands in for it)
            busy_until = t_end if frame.next_hop == BROADCAST else t_end + self.ack_s
            self.sense.on_air(frame.sender, now, busy_until)
            self._on_air(frame, now, t_end)
            return
        # slots counted down before the medium turned busy (none during DIFS)
        counted = (busy[0] - access.wait_start - self.difs_s) / self.slot_s if self.slot_s else 0
        access.slots = max(access.slots - max(int(counted + 1e-6), 0), 0)
        self._sense(access)


class _Access:
    """DCF access state of one attempt: its frame, the backoff slots still to count and
    when the current idle wait began (s)."""

    __slots__ = ("frame", "slots", "wait_start")

    def __init__(self, frame: Frame, slots: int) -> None:
        self.frame = frame
        self.slots = slots
        self.wait_start = 0.0
