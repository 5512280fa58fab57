"""The real-time driver: a sans-IO router on an asyncio loop, a UDP socket and a TUN.

:class:`LiveDriver` is to a Linux host what ``netsim/node.py`` is to the simulator: it feeds
the router events with the current time and carries out the actions it returns, in order.

- Time is ``time.monotonic() - t0`` (seconds since the driver started); ``SetTimer`` maps to
  ``loop.call_at`` on the same monotonic clock, and every firing records how late it was
  (:attr:`LiveDriver.timer_lateness_s`).
- Control messages: one UDP socket bound to port 654 on the radio interface
  (``SO_BINDTODEVICE``), broadcast enabled, marked with ``SO_MARK`` so that unicasts to a
  neighbour leave on the radio (``dataplane.py``). Each ``SendControl`` is sent with the IP
  TTL the router asks for (``IP_TTL`` set per datagram); the TTL of a received datagram is
  read from its ``IP_RECVTTL`` ancillary data. Broadcasts with ``jitter`` wait
  ``U(0, jitter_max_s)`` (RFC 5148) drawn from the seeded generator the driver is given.
  The sender of a datagram is the node whose address is its IPv4 source.
- Data packets: read from the TUN become ``AppSend``; ``SendData`` encapsulates the IPv4
  packet with its routing fields (``wire.py``) and sends it to the next hop's port
  :data:`~ugvnet.live.wire.ENCAP_PORT`; a received encapsulation becomes ``DataReceived``;
  ``Deliver`` writes the packet to the TUN for the local application.
- No link-layer feedback exists on a plain socket, so the driver never raises
  ``LinkFailure``: links break by Hello loss (the router's neighbour timers).
- Several drivers can share one loop (``ugvnet emulate`` runs every node of a run in one
  process): each opens its sockets inside its node's network namespace (``netns``), and a
  socket stays in the namespace it was created in. :meth:`LiveDriver.open`,
  :meth:`~LiveDriver.start` and :meth:`~LiveDriver.stop` are the steps; :meth:`~LiveDriver.run`
  does all three for a daemon that owns its loop.
- An exception raised while the router handles an event (a bug in a user's router, say)
  stops this driver and is reported to ``on_failure`` (asyncio alone would log it and keep
  serving a router in an unknown state); :attr:`LiveDriver.failure` keeps it.

The driver logs route changes (destination, next hop, hop count) after each event and
keeps counters that ``summary`` returns as a JSON-able dict.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import socket
import struct
import time
from collections import Counter
from collections.abc import Callable, Hashable, Iterator
from typing import Any

import numpy as np

from ugvnet.live.dataplane import RADIO_MARK, TunDataPlane, in_netns
from ugvnet.live.wire import (
    ENCAP_PORT,
    WireError,
    cbr_uid_of,
    decode_data,
    encode_data,
    ipv4_fields,
    with_ttl,
)
from ugvnet.routing.aodv.messages import (
    MAX_NODE_INDEX,
    node_to_ipv4,
    node_to_ipv4_int,
)
from ugvnet.routing.base import (
    AODV_PORT,
    BROADCAST,
    Action,
    AppSend,
    CancelTimer,
    ControlReceived,
    DataPacket,
    DataReceived,
    Deliver,
    Drop,
    Event,
    Router,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)

#: ``IP_RECVTTL`` from <linux/in.h> (the socket module does not export it).
IP_RECVTTL = 12
_INT = struct.Struct("i")
_ADHOC_NET = 0x0A000000
_ADHOC_MASK = 0xFFFF0000

log = logging.getLogger("ugvnet.live")


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Collect once, then leave every object alive now out of the garbage collector's later
    passes while the block runs (``gc.freeze``).

    A full collection walks every tracked object: about 83 000 in a 20-node emulation
    (interpreter, numpy, pydantic, the configuration), 257 ms once on the loaded 2-core
    machine, during which no timer fires. Frozen, the same collection took 0.006 ms.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


class RouterFailure(RuntimeError):
    """A router raised an exception while handling an event (the driver has stopped)."""


def _node_of(addr: int) -> int | None:
    """Node index of a 10.0.0.0/16 address (None for anything else)."""
    if addr & _ADHOC_MASK != _ADHOC_NET:
        return None
    node = (addr & 0xFFFF) - 1
    return node if 0 <= node <= MAX_NODE_INDEX else None


def open_radio_socket(iface: str, port: int) -> socket.socket:
    """A non-blocking UDP socket on ``iface``:``port`` with broadcast, ``SO_MARK``
    (:data:`~ugvnet.live.dataplane.RADIO_MARK`) and ``IP_RECVTTL``."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, iface.encode())
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_MARK, RADIO_MARK)
        sock.setsockopt(socket.IPPROTO_IP, IP_RECVTTL, 1)
        sock.bind(("0.0.0.0", port))
        sock.setblocking(False)
    except BaseException:
        sock.close()
        raise
    return sock


def _recv_ttl(ancdata: list[tuple[int, int, bytes]]) -> int | None:
    for level, kind, data in ancdata:
        if level == socket.IPPROTO_IP and kind == socket.IP_TTL and len(data) >= _INT.size:
            return _INT.unpack_from(data)[0]
    return None


def route_view(router: Router, now: float) -> dict[int, tuple[int, int]] | None:
    """Valid routes of ``router`` as ``dest -> (next hop, hop count)``; None for a router
    without an AODV-style ``routes`` table (nothing to log)."""
    table = getattr(router, "routes", None)
    if table is None:
        return None
    return {e.dest: (e.next_hop, e.hop_count) for e in table.entries(now) if e.is_valid(now)}


class LiveDriver:
    """Runs one router on real sockets (see the module docstring).

    Parameters
    ----------
    router:
        The node's router; ``router.address`` is this node's index.
    iface:
        The radio (or veth) interface for control and data datagrams.
    dataplane:
        The TUN data plane (None: control plane only, data actions are counted and dropped).
    rng:
        Generator for broadcast jitter (RFC 5148).
    jitter_max_s:
        Upper bound of the broadcast jitter, seconds.
    cbr_port:
        UDP port of CBR traffic: the driver records delivery paths and first-transmission
        times of CBR packets by their uid (for ``ugvnet emulate``'s metrics).
    on_route_change:
        Called with a log line for every route that appears, changes or disappears.
    netns:
        Network namespace of ``iface`` where the sockets are opened (None: the caller's).
    """

    def __init__(
        self,
        router: Router,
        iface: str,
        dataplane: TunDataPlane | None,
        rng: np.random.Generator,
        jitter_max_s: float = 0.01,
        cbr_port: int = 9,
        on_route_change: Callable[[str], None] | None = None,
        netns: str | None = None,
    ) -> None:
        self.router = router
        self.address = router.address
        self.iface = iface
        self.dataplane = dataplane
        self.rng = rng
        self.jitter_max_s = jitter_max_s
        self.cbr_port = cbr_port
        self.on_route_change = on_route_change
        self.netns = netns
        #: The exception that stopped the router (None while it runs or after a clean stop).
        self.failure: BaseException | None = None
        self._on_failure: Callable[[BaseException], None] | None = None
        self.t0 = 0.0
        self.timers: dict[Hashable, tuple[asyncio.TimerHandle, float]] = {}
        self.timer_lateness_s: list[float] = []
        self.counters: Counter[str] = Counter()
        self.drops: Counter[str] = Counter()
        self.delivered_paths: dict[int, list[int]] = {}
        self.first_tx: dict[int, float] = {}
        self.dropped: dict[int, str] = {}
        self._routes: dict[int, tuple[int, int]] = {}
        self._uid = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ctrl: socket.socket | None = None
        self._data: socket.socket | None = None
        self._own_ip = node_to_ipv4_int(self.address)

    # ------------------------------------------------------------------ clock
    def now(self) -> float:
        """Seconds since the driver started (monotonic clock)."""
        return time.monotonic() - self.t0

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        """Open the control and data sockets on ``iface`` (in namespace ``netns``)."""
        with in_netns(self.netns):
            ctrl = open_radio_socket(self.iface, AODV_PORT)
            try:
                data = open_radio_socket(self.iface, ENCAP_PORT)
            except BaseException:
                ctrl.close()
                raise
        self._ctrl, self._data = ctrl, data

    def start(
        self,
        loop: asyncio.AbstractEventLoop,
        on_failure: Callable[[BaseException], None] | None = None,
    ) -> None:
        """Start the router (time 0 is now) and serve its sockets and timers on ``loop``
        (the sockets are open). ``on_failure`` is called once if the router raises."""
        assert self._ctrl is not None and self._data is not None
        self._loop = loop
        self._on_failure = on_failure
        self.t0 = time.monotonic()
        loop.add_reader(self._ctrl.fileno(), self._guarded, self._on_control_readable)
        loop.add_reader(self._data.fileno(), self._guarded, self._on_data_readable)
        if self.dataplane is not None:
            loop.add_reader(self.dataplane.fd, self._guarded, self._on_tun_readable)
        self._guarded(self._start_router)

    def stop(self) -> None:
        """Cancel the timers, stop reading and close the sockets (idempotent)."""
        self._quiesce()
        for sock in (self._ctrl, self._data):
            if sock is not None:
                sock.close()
        self._ctrl = self._data = None

    async def run(self, stop: asyncio.Event) -> None:
        """Open the sockets, start the router and serve until ``stop`` is set
        (:class:`RouterFailure` if the router raised)."""
        self.open()
        try:
            self.start(asyncio.get_running_loop(), lambda _exc: stop.set())
            await stop.wait()
        finally:
            self.stop()
        if self.failure is not None:
            raise RouterFailure(
                f"node {self.address}: router failed: {self.failure!r}"
            ) from self.failure

    def _quiesce(self) -> None:
        for handle, _ in self.timers.values():
            handle.cancel()
        self.timers.clear()
        if self._loop is not None:
            for sock in (self._ctrl, self._data):
                if sock is not None:
                    self._loop.remove_reader(sock.fileno())
            if self.dataplane is not None and self.dataplane.is_open:
                self._loop.remove_reader(self.dataplane.fd)

    def _start_router(self) -> None:
        now = self.now()
        self._dispatch(self.router.start(now), now)

    def _guarded(self, callback: Callable[..., None], *args: Any) -> None:
        """Run an event callback; an exception stops this driver (module docstring)."""
        if self.failure is not None or self._ctrl is None:
            return  # stopped: a jittered send or a reader woken in the same loop turn
        try:
            callback(*args)
        except Exception as exc:
            self.failure = exc
            log.error("node %d: router failed: %r", self.address, exc)
            self._quiesce()
            if self._on_failure is not None:
                self._on_failure(exc)

    # ------------------------------------------------------------------ events in
    def _handle(self, event: Event) -> None:
        now = self.now()
        self._dispatch(self.router.handle(now, event), now)

    def _on_control_readable(self) -> None:
        assert self._ctrl is not None
        while True:
            try:
                payload, anc, _flags, (src, _port) = self._ctrl.recvmsg(65535, 64)
            except BlockingIOError:
                return
            sender = self._sender(src)
            if sender is None:
                continue
            ttl = _recv_ttl(anc)
            self.counters["control_rx"] += 1
            self._handle(ControlReceived(payload, sender, 1 if ttl is None else ttl))

    def _sender(self, src: str) -> int | None:
        a, b, c, d = (int(x) for x in src.split("."))
        addr = (a << 24) | (b << 16) | (c << 8) | d
        if addr == self._own_ip:  # our own broadcast, looped back by the kernel
            return None
        node = _node_of(addr)
        if node is None:
            self.counters["foreign_rx"] += 1
        return node

    def _on_data_readable(self) -> None:
        assert self._data is not None
        while True:
            try:
                datagram, (src, _port) = self._data.recvfrom(65535)
            except BlockingIOError:
                return
            sender = self._sender(src)
            if sender is None:
                continue
            try:
                visited, local_hops, ip_packet = decode_data(datagram)
            except WireError:
                self.counters["data_malformed"] += 1
                continue
            packet = self._packet(ip_packet, tuple(visited), local_hops)
            if packet is None:
                self.counters["data_malformed"] += 1
                continue
            self.counters["data_rx"] += 1
            self._handle(DataReceived(packet, sender))

    def _on_tun_readable(self) -> None:
        assert self.dataplane is not None
        while True:
            ip_packet = self.dataplane.read()
            if ip_packet is None:
                return
            packet = self._packet(ip_packet, (), 0)
            if packet is None or packet.src != self.address:
                self.counters["tun_not_routable"] += 1  # IPv6, broadcast, foreign source
                continue
            self.counters["app_packets"] += 1
            self._handle(AppSend(packet))

    def _packet(
        self, ip_packet: bytes, visited: tuple[int, ...], local_hops: int
    ) -> DataPacket | None:
        """The header of ``ip_packet``: from the TUN (nothing visited yet) or as the
        neighbour sent it (``visited`` ends with that neighbour)."""
        fields = ipv4_fields(ip_packet)
        if fields is None:
            return None
        src, dst = _node_of(fields[0]), _node_of(fields[1])
        if src is None or dst is None:
            return None
        self._uid += 1
        return DataPacket(
            uid=self._uid,
            src=src,
            dst=dst,
            size_bytes=len(ip_packet),
            created_s=self.now(),
            ttl=fields[2],
            hops=max(len(visited) - 1, 0),
            visited=visited,
            local_hops=local_hops,
            datagram=ip_packet,
        )

    def _fire(self, key: Hashable) -> None:
        _, due = self.timers.pop(key)
        self.timer_lateness_s.append(time.monotonic() - due)
        self._handle(TimerExpired(key))

    # ------------------------------------------------------------------ actions out
    def _dispatch(self, actions: list[Action], now: float) -> None:
        for action in actions:
            if isinstance(action, SetTimer):
                old = self.timers.pop(action.key, None)
                if old is not None:
                    old[0].cancel()
                due = self.t0 + max(action.at_s, now)
                assert self._loop is not None
                handle = self._loop.call_at(due, self._guarded, self._fire, action.key)
                self.timers[action.key] = (handle, due)
            elif isinstance(action, CancelTimer):
                old = self.timers.pop(action.key, None)
                if old is not None:
                    old[0].cancel()
            elif isinstance(action, SendControl):
                self._send_control(action)
            elif isinstance(action, SendData):
                self._send_data(action, now)
            elif isinstance(action, Deliver):
                self._deliver(action.packet)
            elif isinstance(action, Drop):
                self.drops[str(action.reason)] += 1
                uid = cbr_uid_of(action.packet.datagram, self.cbr_port)
                if uid is not None:
                    self.dropped[uid] = str(action.reason)
            else:
                raise TypeError(f"node {self.address}: unknown action {action!r}")
        self._log_route_changes(now)

    def _send_control(self, action: SendControl) -> None:
        if action.ttl < 1:
            self.counters["control_ttl_drops"] += 1
            return
        if action.jitter and action.next_hop == BROADCAST and self.jitter_max_s > 0:
            assert self._loop is not None
            delay = float(self.rng.random()) * self.jitter_max_s
            self._loop.call_later(delay, self._guarded, self._transmit_control, action)
        else:
            self._transmit_control(action)

    def _transmit_control(self, action: SendControl) -> None:
        assert self._ctrl is not None
        dest = "255.255.255.255" if action.next_hop == BROADCAST else node_to_ipv4(action.next_hop)
        self._ctrl.setsockopt(socket.IPPROTO_IP, socket.IP_TTL, action.ttl)
        try:
            self._ctrl.sendto(action.payload, (dest, AODV_PORT))
        except OSError as exc:  # e.g. ENOBUFS, or the interface went down
            self.counters["control_send_errors"] += 1
            log.warning("node %d: control send to %s failed: %s", self.address, dest, exc)
            return
        self.counters["control_tx"] += 1
        self.counters["control_bytes"] += len(action.payload) + 28

    def _send_data(self, action: SendData, now: float) -> None:
        assert self._data is not None
        packet = action.packet
        ip_packet = with_ttl(packet.datagram, packet.ttl)
        if packet.src == self.address:
            uid = cbr_uid_of(ip_packet, self.cbr_port)
            if uid is not None and uid not in self.first_tx:
                self.first_tx[uid] = time.monotonic()
        datagram = encode_data(packet.visited, packet.local_hops, ip_packet)
        self._data.setsockopt(socket.IPPROTO_IP, socket.IP_TTL, 1)
        try:
            self._data.sendto(datagram, (node_to_ipv4(action.next_hop), ENCAP_PORT))
        except OSError as exc:
            self.counters["data_send_errors"] += 1
            log.warning("node %d: data send failed: %s", self.address, exc)
            return
        self.counters["data_tx"] += 1

    def _deliver(self, packet: DataPacket) -> None:
        ip_packet = with_ttl(packet.datagram, packet.ttl)
        uid = cbr_uid_of(ip_packet, self.cbr_port)
        if uid is not None:
            self.delivered_paths[uid] = list(packet.visited)  # the router appended us
        self.counters["data_delivered"] += 1
        if self.dataplane is not None:
            self.dataplane.write(ip_packet)

    def _log_route_changes(self, now: float) -> None:
        view = route_view(self.router, now)
        if view is None or view == self._routes:
            return
        if self.on_route_change is not None:
            for dest in sorted(set(view) | set(self._routes)):
                new, old = view.get(dest), self._routes.get(dest)
                if new == old:
                    continue
                if new is None:
                    line = f"route {node_to_ipv4(dest)} lost"
                else:
                    line = f"route {node_to_ipv4(dest)} via {node_to_ipv4(new[0])} hops {new[1]}"
                self.on_route_change(f"t={now:.3f}s {line}")
        self._routes = view

    # ------------------------------------------------------------------ report
    def summary(self) -> dict[str, Any]:
        """Counters, router stats, timer lateness (ms) and CBR records, JSON-able."""
        late = np.array(self.timer_lateness_s, dtype=float) * 1e3
        return {
            "address": self.address,
            "counters": dict(self.counters),
            "drops": dict(self.drops),
            "router": {k: v for k, v in self.router.stats.items() if isinstance(v, int)},
            "timers_fired": int(late.size),
            "timer_late_ms_mean": float(late.mean()) if late.size else None,
            "timer_late_ms_p99": float(np.percentile(late, 99)) if late.size else None,
            "timer_late_ms_max": float(late.max()) if late.size else None,
            "delivered_paths": {str(k): v for k, v in self.delivered_paths.items()},
            "first_tx": {str(k): v for k, v in self.first_tx.items()},
            "dropped": {str(k): v for k, v in self.dropped.items()},
        }
