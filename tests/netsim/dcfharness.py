"""Drive the ``dcf`` MAC directly: static nodes, frames handed in at chosen times, and a
record of every frame on the air and every reception (for the timeline tests)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.channel import build_channel
from ugvnet.netsim.config import ChannelConfig, LinkConfig
from ugvnet.netsim.frame import CONTROL, DATA, IP_UDP_HEADER_BYTES, Frame
from ugvnet.netsim.kernel import Kernel
from ugvnet.netsim.mac.dcf import MPDU_ACK, MPDU_CTS, MPDU_DATA, MPDU_RTS, DcfMac
from ugvnet.netsim.metrics import MetricsCollector
from ugvnet.netsim.topology import PositionTable
from ugvnet.routing.base import BROADCAST, ControlReceived, DataPacket

KIND_NAMES = {MPDU_DATA: "DATA", MPDU_ACK: "ACK", MPDU_RTS: "RTS", MPDU_CTS: "CTS"}

# 802.11b numbers from the standard (IEEE 802.11-2016 §16.4.4, §10.3.2.3), written out
SLOT = 20e-6
SIFS = 10e-6
DIFS = SIFS + 2 * SLOT  # 50 us
PLCP = 192e-6  # long preamble 144 bits + PLCP header 48 bits at 1 Mb/s
ACK_AIR = PLCP + 14 * 8 / 1e6  # 304 us
EIFS = SIFS + ACK_AIR + DIFS  # 364 us
ACK_TIMEOUT = SIFS + SLOT + PLCP  # aSIFSTime + aSlotTime + aRxPHYStartDelay
MAC_OVERHEAD = 24 + 8 + 4  # MAC header, LLC/SNAP, FCS


@dataclass
class OnAir:
    sender: int
    kind: str
    dst: int
    t_start: float
    t_end: float
    receivers: np.ndarray
    power_mw: np.ndarray
    serial: int
    delay_s: np.ndarray  # propagation delay to each receiver (zeros when neglected)

    def arrival(self, node: int) -> float:
        """When the frame reaches ``node`` (one of its receivers), s."""
        return self.t_start + float(self.delay_s[list(self.receivers).index(node)])


@dataclass
class Sink:
    """A node driver stand-in: hands the MAC queued frames one at a time, records the rest."""

    address: int
    mac: DcfMac | None = None
    queue: list[Frame] = field(default_factory=list)
    busy: bool = False
    received: list[tuple[float, Frame | ControlReceived]] = field(default_factory=list)
    failed: list[tuple[float, Frame]] = field(default_factory=list)
    expired: list[tuple[float, Frame]] = field(default_factory=list)
    done: list[float] = field(default_factory=list)

    @property
    def router(self) -> Sink:
        """The sink stands in for the router too: the MAC hands a broadcast control
        frame's event straight to ``router.handle`` (as the node driver's router)."""
        return self

    def handle(self, now: float, event: ControlReceived) -> list:
        """A broadcast control frame arrived intact: recorded as its event (which has
        the frame's ``sender``, ``payload`` and ``ttl``)."""
        self.received.append((now, event))
        return []

    def enqueue(self, frame: Frame, now: float) -> None:
        frame.queued_s = now  # as the node driver: the queue lifetime counts from here
        if self.busy:
            self.queue.append(frame)
        else:
            self.busy = True
            self.mac.transmit(frame, now)

    def receive(self, frame: Frame, now: float, t_tx: float) -> None:
        self.received.append((now, frame))

    def transmit_done(self, now: float) -> None:
        self.done.append(now)
        if self.queue:
            self.mac.transmit(self.queue.pop(0), now)
        else:
            self.busy = False

    def link_failed(self, frame: Frame, now: float) -> None:
        self.failed.append((now, frame))

    def frame_expired(self, frame: Frame, now: float) -> None:
        self.expired.append((now, frame))

    def dispatch(self, actions: list, now: float) -> None:
        raise AssertionError("the harness has no router")


class Harness:
    """``positions`` (n, 2) metres; ``link`` / ``channel`` are config dicts."""

    def __init__(
        self,
        positions,
        link: dict | None = None,
        channel: dict | None = None,
        seed: int = 1,
        duration_s: float = 10.0,
        propagation_speed_mps: float = 3e8,
    ) -> None:
        pos = np.asarray(positions, dtype=float)
        self.link = LinkConfig.model_validate({"mac": "dcf", **(link or {})})
        self.channel_config = ChannelConfig.model_validate(channel or {})
        channel_model = build_channel(self.channel_config)
        self.kernel = Kernel()
        self.metrics = MetricsCollector()
        self.seed = seed
        topo = PositionTable(
            StaticMobility(pos, duration_s),
            duration_s,
            0.1,
            DcfMac.search_radius_m(self.link, channel_model),
        )
        self.mac = DcfMac(
            self.kernel,
            topo,
            channel_model,
            self.link,
            np.random.default_rng(seed),
            self.metrics,
            propagation_speed_mps,
        )
        self.sinks = [Sink(i, self.mac) for i in range(len(pos))]
        self.mac.attach(self.sinks)
        self.on_air: list[OnAir] = []
        self.decoded: list[tuple[int, int]] = []  # (node, serial)
        self.errored: list[tuple[int, int]] = []
        phy = self.mac.phy
        start, end = phy.start, phy.end

        def record(sig, delays):
            """Log ``sig`` as OnAir, its receivers in increasing order."""
            order = np.argsort(sig.receivers, kind="stable")
            self.on_air.append(
                OnAir(
                    sig.sender,
                    KIND_NAMES[sig.info.kind],
                    sig.info.dst,
                    sig.t_start,
                    sig.t_end,
                    np.array(sig.receivers, dtype=np.intp)[order],
                    np.array(sig.power_mw, dtype=float)[order],
                    sig.serial,
                    np.array(delays, dtype=float)[order],
                )
            )

        def spy_start(sender, t, t_end, rate, info):
            sig, busy = start(sender, t, t_end, rate, info)
            record(sig, np.zeros(len(sig.receivers)))
            return sig, busy

        def spy_end(sig):
            decoded, errored = end(sig)
            self.decoded += [(int(r), sig.serial) for r in decoded]
            self.errored += [(int(r), sig.serial) for r in errored]
            return decoded, errored

        phy.start, phy.end = spy_start, spy_end
        # with link.dcf.propagation_delay: the same record, each receiver at its instants
        self.arrivals: list[tuple[int, int, float]] = []  # (node, serial, t)
        self.departures: list[tuple[int, int, float]] = []
        start_delayed, arrive, arrive_all = phy.start_delayed, phy.arrive, phy.arrive_all
        leave = phy.leave

        def spy_start_delayed(sender, t, t_end, rate, info):
            sig, delays = start_delayed(sender, t, t_end, rate, info)
            record(sig, delays)
            return sig, delays

        def spy_arrive(sig, k, t, t_end):
            self.arrivals.append((int(sig.receivers[k]), sig.serial, t))
            return arrive(sig, k, t, t_end)

        def spy_arrive_all(sig, delays):
            self.arrivals += [
                (int(r), sig.serial, sig.t_start + d)
                for r, d in zip(sig.receivers, delays, strict=True)
            ]
            return arrive_all(sig, delays)

        def spy_leave(sig, k):
            decoded, errored = leave(sig, k)
            node = int(sig.receivers[k])
            self.departures.append((node, sig.serial, self.kernel.now))
            if decoded:
                self.decoded.append((node, sig.serial))
            if errored:
                self.errored.append((node, sig.serial))
            return decoded, errored

        phy.start_delayed, phy.arrive, phy.leave = spy_start_delayed, spy_arrive, spy_leave
        phy.arrive_all = spy_arrive_all

    def backoff_draws(self, highs: list[int]) -> list[int]:
        """The backoffs the MAC's generator yields for windows ``U{0..high}`` in order
        (the MAC draws from a child spawned from the channel generator)."""
        rng = np.random.default_rng(self.seed).spawn(1)[0]
        return [int(rng.integers(0, h + 1)) for h in highs]

    def send_at(self, t: float, sender: int, next_hop: int, payload_bytes: int = 512) -> Frame:
        """Hand a frame of ``payload_bytes`` (UDP payload) to ``sender`` at ``t``."""
        if next_hop == BROADCAST:
            frame = Frame(
                CONTROL,
                sender,
                BROADCAST,
                1,
                payload_bytes + IP_UDP_HEADER_BYTES,
                bytes(payload_bytes),
            )
        else:
            packet = DataPacket(
                uid=len(self.on_air), src=sender, dst=next_hop, size_bytes=512, created_s=t
            )
            frame = Frame(
                DATA, sender, next_hop, 64, payload_bytes + IP_UDP_HEADER_BYTES, None, packet
            )
        self.kernel.schedule(t, lambda f: self.sinks[sender].enqueue(f, self.kernel.now), frame)
        return frame

    def run(self, until_s: float = 1.0) -> None:
        self.kernel.run(until_s)

    def frames(self, sender: int | None = None, kind: str | None = None) -> list[OnAir]:
        return [
            f
            for f in self.on_air
            if (sender is None or f.sender == sender) and (kind is None or f.kind == kind)
        ]


def data_air(ip_bytes: int, rate_bps: float) -> float:
    """PLCP + MPDU (IP datagram + MAC overhead) at ``rate_bps``, seconds."""
    return PLCP + (ip_bytes + MAC_OVERHEAD) * 8 / rate_bps
