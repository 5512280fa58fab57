"""The node driver: carries out a sans-IO router's actions in the simulator.

One :class:`NodeDriver` per node wraps a :class:`~ugvnet.routing.base.Router`. It feeds the
router events (received frames, timers, application packets, link-layer feedback,
service events) with the current simulated time and carries out the returned actions in
order:

- ``SendControl``: a UDP/654 datagram with the router's bytes unchanged and the given IP
  TTL; broadcasts with ``jitter`` wait ``U(0, jitter_max_s)`` first (RFC 5148). A TTL below
  1 is not sent (counted as ``control_ttl_drops``). The receiver sees the TTL the sender
  put in the header; decrementing it before a re-broadcast is the router's job (as AODV
  implementations read the IP TTL of a received RREQ).
- ``SendData``: the datagram goes to the FIFO transmit queue, with the header the router
  returned (headers are immutable: the driver never changes one); the MAC reports the
  source's first transmission to the metrics (``MetricsCollector.first_transmission``).
- ``Deliver`` / ``Drop``: counted in the metrics.
- ``SetTimer`` / ``CancelTimer``: kernel entries by key, replaced or cancelled lazily.

A full queue drops the frame (``queue_overflow``); a data frame the MAC discards unsent
for outstaying its queue lifetime (``link.dcf.queue_lifetime_s``) is counted as
``queue_expired``. The driver records each data packet's
hop path (who handed it to whom, when) so tests can check it travelled over real links.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING

import numpy as np

from ugvnet.netsim.frame import CONTROL, DATA, IP_UDP_HEADER_BYTES, Frame, LinkLayer
from ugvnet.routing.base import (
    BROADCAST,
    AppSend,
    CancelTimer,
    ControlReceived,
    DataReceived,
    Deliver,
    Drop,
    DropReason,
    Event,
    LinkFailure,
    Router,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)

if TYPE_CHECKING:
    from ugvnet.netsim.kernel import Handle, Kernel
    from ugvnet.netsim.metrics import MetricsCollector

#: Drop reason of a data frame the MAC discarded unsent after its queue lifetime (a reason
#: of the link layer's, so it appears in ``metrics["drops"]`` only in runs that have one).
QUEUE_EXPIRED = "queue_expired"


class JitterSource:
    """Uniform ``[0, max_s)`` delays drawn in blocks from one generator (cheap per draw,
    and the sequence is the same as drawing them one by one in event order)."""

    __slots__ = ("_rng", "_max_s", "_block", "_buf", "_i")

    def __init__(self, rng: np.random.Generator, max_s: float, block: int = 4096) -> None:
        self._rng = rng
        self._max_s = max_s
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def draw(self) -> float:
        """The next delay in seconds."""
        if self._i >= len(self._buf):
            self._buf = (self._rng.random(self._block) * self._max_s).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v


class NodeDriver:
    """Runs one node: its router, transmit queue and timers."""

    __slots__ = (
        "address",
        "router",
        "kernel",
        "medium",
        "metrics",
        "jitter",
        "queue",
        "queue_frames",
        "busy",
        "timers",
        "_fire_cb",
        "_fire_when_due_cb",
        "_router_handle",
    )

    def __init__(
        self,
        address: int,
        router: Router,
        kernel: Kernel,
        medium: LinkLayer,
        metrics: MetricsCollector,
        jitter: JitterSource | None,
        queue_frames: int,
    ) -> None:
        self.address = address
        self.router = router
        self.kernel = kernel
        self.medium = medium
        self.metrics = metrics
        self.jitter = jitter
        self.queue: deque[Frame] = deque()
        self.queue_frames = queue_frames
        self.busy = False
        self.timers: dict[Hashable, Handle] = {}
        self._fire_cb = self._fire  # one bound method for every timer, not one per timer
        self._fire_when_due_cb = self._fire_when_due
        self._router_handle = router.handle  # (bound once: every timer and frame calls it)

    # ------------------------------------------------------------------ events in
    def start(self, now: float) -> None:
        """Power on: carry out the router's start actions."""
        self.dispatch(self.router.start(now), now)

    def handle(self, now: float, event: Event) -> None:
        """Give ``event`` to the router at time ``now`` and carry out its actions."""
        self.dispatch(self.router.handle(now, event), now)

    def app_send(self, now: float, packet) -> None:
        """The application hands ``packet`` to the network layer."""
        self.dispatch(self.router.handle(now, AppSend(packet)), now)

    def receive(self, frame: Frame, now: float, t_tx: float) -> None:
        """A frame from ``frame.sender``, whose transmission started at ``t_tx``, arrived
        intact at time ``now``."""
        if frame.kind == DATA:
            packet = frame.packet
            assert packet is not None  # a data frame carries its datagram
            self.metrics.hop(packet, frame.sender, self.address, t_tx)
            event: Event = DataReceived(packet, frame.sender)
        else:
            assert frame.payload is not None  # a control frame carries its message
            unicast = frame.next_hop != BROADCAST
            event = ControlReceived(frame.payload, frame.sender, frame.ttl, unicast)
        actions = self._router_handle(now, event)
        if actions:
            self.dispatch(actions, now)

    def link_failed(self, frame: Frame, now: float) -> None:
        """Link-layer feedback: a unicast could not be delivered after all retries."""
        if frame.kind == DATA:
            event = LinkFailure(frame.next_hop, packet=frame.packet)
        else:
            event = LinkFailure(frame.next_hop, payload=frame.payload)
        self.dispatch(self.router.handle(now, event), now)

    def frame_expired(self, frame: Frame, now: float) -> None:
        """The MAC discarded ``frame`` unsent: it outstayed the queue lifetime."""
        if frame.kind == DATA:
            assert frame.packet is not None  # a data frame carries its datagram
            self.metrics.drop(frame.packet, QUEUE_EXPIRED, self.address, now)

    def _fire(self, event: TimerExpired) -> None:
        key = event.key
        handle = self.timers.pop(key)  # the entry the kernel is running now
        kernel = self.kernel
        now = kernel.now
        actions = self._router_handle(now, event)
        if not actions:
            return
        if len(actions) == 1:
            action = actions[0]
            if type(action) is SetTimer and action.key == key and action.due is None:
                # The timer re-arms itself (a neighbour heard again before its expiry: most
                # timer events of a run with Hellos): its entry, event included, goes back
                # on the heap, ordered as the new entry dispatch() would schedule.
                at = action.at_s
                self.timers[key] = kernel.reschedule(handle, at if at > now else now)
                return
        self.dispatch(actions, now)

    def _fire_when_due(self, timer: tuple[TimerExpired, Callable[[], float | None]]) -> None:
        # A timer set with SetTimer.due: while its work is not due yet, re-arm it where it
        # will be, as the router promised to answer; the same heap order as _fire's re-arm
        # (the next seq, taken at this instant), without the router's call.
        event, due = timer
        kernel = self.kernel
        at = due()
        if at is not None and at > kernel.now:
            kernel.reschedule(self.timers[event.key], at)
            return
        self._fire(event)  # due: the router decides (its re-arm carries due, so dispatch)

    # ------------------------------------------------------------------ actions out
    def dispatch(self, actions: list, now: float) -> None:
        """Carry out ``actions`` in order at time ``now``."""
        for action in actions:
            kind = type(action)
            # most frequent first (a 100-node AODV run: timers > control > data)
            if kind is SetTimer:
                timers = self.timers
                old = timers.get(action.key)
                if old is not None:
                    old.cancel()
                kernel = self.kernel
                at = action.at_s if action.at_s > kernel.now else kernel.now
                due = action.due
                if due is None:
                    timers[action.key] = kernel.schedule(
                        at, self._fire_cb, TimerExpired(action.key)
                    )
                else:
                    timers[action.key] = kernel.schedule(
                        at, self._fire_when_due_cb, (TimerExpired(action.key), due)
                    )
            elif kind is SendControl:
                self._send_control(action, now)
            elif kind is SendData:
                packet = action.packet
                frame = Frame(
                    DATA,
                    self.address,
                    action.next_hop,
                    packet.ttl,
                    packet.size_bytes + IP_UDP_HEADER_BYTES,
                    None,
                    packet,
                )
                self.enqueue(frame, now)
            elif kind is CancelTimer:
                old = self.timers.pop(action.key, None)
                if old is not None:
                    old.cancel()
            elif kind is Deliver:
                self.metrics.deliver(action.packet, self.address, now)
            elif kind is Drop:
                self.metrics.drop(action.packet, action.reason, self.address, now)
            else:
                raise TypeError(f"node {self.address}: unknown action {action!r}")

    def _send_control(self, action: SendControl, now: float) -> None:
        if action.ttl < 1:
            self.metrics.control_ttl_drops += 1
            return
        frame = Frame(
            CONTROL,
            self.address,
            action.next_hop,
            action.ttl,
            len(action.payload) + IP_UDP_HEADER_BYTES,
            action.payload,
        )
        if action.jitter and action.next_hop == BROADCAST and self.jitter is not None:
            self.kernel.schedule(now + self.jitter.draw(), self._enqueue_later, frame)
        else:
            self.enqueue(frame, now)

    def _enqueue_later(self, frame: Frame) -> None:
        self.enqueue(frame, self.kernel.now)

    # ------------------------------------------------------------------ transmit queue
    def enqueue(self, frame: Frame, now: float) -> None:
        """Put ``frame`` on the FIFO transmit queue (start at once if the radio is idle)."""
        frame.queued_s = now
        if not self.busy:
            self.busy = True
            self.medium.transmit(frame, now)
            return
        if len(self.queue) >= self.queue_frames:
            if frame.kind == DATA:
                assert frame.packet is not None  # a data frame carries its datagram
                self.metrics.drop(frame.packet, DropReason.QUEUE_OVERFLOW, self.address, now)
            else:
                self.metrics.control_queue_drops += 1
            return
        self.queue.append(frame)

    def transmit_done(self, now: float) -> None:
        """The radio finished a frame at ``now``: start the next queued one, if any."""
        if self.queue:
            self.medium.transmit(self.queue.popleft(), now)
        else:
            self.busy = False
