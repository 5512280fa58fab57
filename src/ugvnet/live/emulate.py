"""``ugvnet emulate``: N network namespaces on one emulated medium, links switched by the
mobility model, a real router per node, CBR over real UDP sockets.

Layout of a run with id ``RUN`` (every object lives in a namespace named
``ugvemu-RUN-*``, so the host's own interfaces, routes and nftables ruleset are never
touched, and no packet can leave):

- ``ugvemu-RUN-m``, the medium: a bridge ``br0`` with one veth port ``p<i>`` per node, and
  the nftables table ``bridge ugvnet`` whose forward chain drops every frame unless
  ``(in port, out port)`` is in the set ``links``. The set is replaced atomically (one
  ``nft -f`` transaction) whenever the link set changes, evaluated every
  ``link_interval_s`` (0.1 s) from the mobility model's positions (unit disk of
  ``channel.range_m``) or from an explicit :class:`LinkSchedule`.
- ``ugvemu-RUN-<i>``, node i: ``eth0`` (the other end of ``p<i>``) with ``10.0.x.y/32`` and
  MAC ``02:00:0a:00:x:y`` as in the simulator's pcap, node i's TUN data plane and policy
  routes (``dataplane.py``), and node i's router sockets.
- One process, one asyncio loop: the emulator runs every node's router in a
  :class:`~ugvnet.live.driver.LiveDriver` on its own loop, next to the link switching and
  the CBR sources and sinks. Each node's sockets and TUN device are created with the thread
  briefly inside the node's namespace (:func:`~ugvnet.live.dataplane.in_netns`) and stay
  bound to it, so the kernel still routes each namespace's packets on its own and ``ping``
  in a namespace works as on a separate host. One process instead of one per node keeps
  the timers on time: N Python processes on a few cores wait for each other's time slices.
- Links of the medium can lose frames (``link_loss``: each frame on each link independently
  with that probability, an nftables ``numgen random`` match in the same forward chain) and
  delay them (``link_delay_ms``: tc netem on every port of the bridge, so each frame is
  delayed once, on its way to its receiver).
- ``/run/ugvnet/RUN.pid`` holds the pid of the emulator, so ``--cleanup`` can tell a run
  whose emulator died (``kill -9``) from one that is running.

CBR: for each flow a UDP socket in the source's namespace sends the simulator's payload
(flow, seq, uid) to the destination's port ``traffic.port`` with IP TTL ``traffic.ttl`` at
``start + k / rate`` (s after the routers start); a socket in the destination's namespace
receives them. Metrics are those of ``ugvnet simulate`` (``netsim/metrics.py``), computed
from these real packets plus what each node's driver recorded (the hop path of every
delivered packet, the source's first transmission of each, drops by reason, control
packets sent).

With ``pcap`` set, ``dumpcap`` captures every frame as it enters the medium from a node
(port ``p<i>``, frames with node i's source MAC), i.e. once per transmission and before
link filtering, as the simulator's pcap records every frame put on the air (pcapng).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ugvnet.errors import InputError
from ugvnet.live.dataplane import NETNS_DIR as _NETNS_DIR
from ugvnet.live.dataplane import TunDataPlane, in_netns
from ugvnet.live.driver import IP_RECVTTL, LiveDriver, frozen_heap
from ugvnet.live.wire import cbr_header, cbr_payload
from ugvnet.mobility import registry as mobility_registry
from ugvnet.mobility.base import NodeMobility
from ugvnet.netsim.config import SimulationConfig
from ugvnet.netsim.metrics import MetricsCollector, reachability
from ugvnet.netsim.traffic import flow_pairs, generation_times
from ugvnet.processes import process_alive
from ugvnet.routing import registry as protocol_registry
from ugvnet.routing.aodv.messages import node_to_ipv4, node_to_ipv4_int
from ugvnet.routing.base import DataPacket

_log = logging.getLogger("ugvnet.live")


def _log_route_change(node: int, line: str) -> None:
    _log.debug("node %d %s", node, line)


NS_MARK = "ugvemu-"
RUN_DIR = Path("/run/ugvnet")
NETNS_DIR = Path(_NETNS_DIR)
_RUN_ID = re.compile(r"^[a-z0-9]{1,16}$")
NFT_TABLE = "ugvnet"
#: Every router on one loop (3 file descriptors per node): beyond this one core cannot serve
#: the Hellos of a dense run on time long before the host runs out of namespaces.
MAX_NODES = 200
#: The routers start at random instants within this many seconds before the run's time 0
#: (s; RFC 3561's HELLO_INTERVAL), as real nodes boot one by one. Started together, every
#: node's Hello timer is in phase with the others and with the CBR start (a whole second),
#: and a Hello suppressed by an RREQ broadcast a few ms after the previous Hello (§6.9)
#: leaves the neighbours two intervals of silence, the whole neighbour lifetime: started
#: together, 20 nodes lost 4-15 neighbours in the first 3 s (bench_live_timers, SCHED_RR).
START_SPREAD_S = 1.0
#: Seconds the capture gets after the last frame before it is stopped: over libpcap's
#: 250 ms block timeout (TPACKET_V3), so the last block reaches the file.
CAPTURE_DRAIN_S = 0.6
#: Upper bound of ``link_delay_ms`` (ms): a MANET link, not a satellite hop.
MAX_LINK_DELAY_MS = 10_000.0

Pair = tuple[int, int]
#: Links at time t (s since the start): a set of unordered pairs (a < b) that hear each other.
LinkSchedule = Callable[[float], frozenset[Pair]]


class EmulationError(RuntimeError):
    """The emulation could not go on (a node's router failed, a tool failed)."""


def node_mac(node: int) -> str:
    """MAC of node ``node``'s medium interface (as in ``netsim/pcap.py``)."""
    raw = b"\x02\x00" + struct.pack(">I", node_to_ipv4_int(node))
    return ":".join(f"{b:02x}" for b in raw)


def validate_run_id(run_id: str) -> str:
    """``run_id`` if it is 1-16 lower-case letters or digits, else :class:`InputError`."""
    if not _RUN_ID.match(run_id):
        raise InputError("prefix", run_id, "1-16 lower-case letters or digits")
    return run_id


def default_run_id() -> str:
    """A run id unique on this host while the run lives: the emulator's pid."""
    return f"r{os.getpid()}"


def range_links(mobility: NodeMobility, range_m: float, duration_s: float) -> LinkSchedule:
    """Unit-disk links from ``mobility``'s positions (metres) at ``t`` (clamped to the run)."""
    n = mobility.n_nodes
    iu = np.triu_indices(n, 1)

    def links_at(t_s: float) -> frozenset[Pair]:
        pos = mobility.positions(min(max(t_s, 0.0), duration_s))
        z = pos[:, 0] + 1j * pos[:, 1]
        near = np.abs(z[:, None] - z[None, :])[iu] <= range_m
        return frozenset(zip(iu[0][near].tolist(), iu[1][near].tolist(), strict=True))

    return links_at


def scheduled_links(
    initial: Iterable[Pair], changes: Iterable[tuple[float, Pair, bool]]
) -> LinkSchedule:
    """A :data:`LinkSchedule` from an initial link set and ``(time s, pair, up)`` changes."""
    base = frozenset((min(a, b), max(a, b)) for a, b in initial)
    steps = sorted(((t, (min(a, b), max(a, b)), up) for t, (a, b), up in changes))

    def links_at(t_s: float) -> frozenset[Pair]:
        cur = set(base)
        for t, pair, up in steps:
            if t > t_s:
                break
            (cur.add if up else cur.discard)(pair)
        return frozenset(cur)

    return links_at


# ============================================================================ namespaces
def _netns_inode(name: str) -> tuple[int, int] | None:
    try:
        st = os.stat(NETNS_DIR / name)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def pids_in_netns(name: str) -> list[int]:
    """Processes whose network namespace is ``name`` (as ``ip netns pids`` finds them)."""
    target = _netns_inode(name)
    if target is None:
        return []
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            st = os.stat(f"/proc/{entry}/ns/net")
        except OSError:
            continue
        if (st.st_dev, st.st_ino) == target:
            pids.append(int(entry))
    return pids


def list_run_namespaces(run_id: str | None = None) -> list[str]:
    """Namespaces made by the emulator (of run ``run_id``, or of every run)."""
    from pyroute2 import netns

    mark = NS_MARK if run_id is None else f"{NS_MARK}{run_id}-"
    return sorted(n for n in netns.listnetns() if n.startswith(mark))


def _run_of(namespace: str) -> str:
    return namespace[len(NS_MARK) :].rsplit("-", 1)[0]


def _owner(run_id: str) -> int | None:
    try:
        return int((RUN_DIR / f"{run_id}.pid").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _ip_netns(verb: str, name: str) -> None:
    """``ip netns add|del NAME`` (iproute2 owns the /run/netns mounts; it also serialises
    concurrent creations correctly, which pyroute2's ``netns.create`` does not)."""
    done = subprocess.run(["ip", "netns", verb, name], capture_output=True, text=True)
    if done.returncode != 0 and not (verb == "del" and not (NETNS_DIR / name).exists()):
        raise EmulationError(f"ip netns {verb} {name}: {done.stderr.strip()}")


def _ip_batch(namespace: str, commands: list[str]) -> None:
    """Run ``ip`` commands in ``namespace`` in one ``ip -batch`` process."""
    done = subprocess.run(
        ["ip", "-n", namespace, "-batch", "-"],
        input="\n".join(commands) + "\n",
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise EmulationError(f"ip -n {namespace}: {done.stderr.strip()}")


def remove_namespace(name: str) -> None:
    """Kill every process left in namespace ``name``, then delete it."""
    for pid in pids_in_netns(name):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 5.0
    while pids_in_netns(name) and time.monotonic() < deadline:
        time.sleep(0.02)
    _ip_netns("del", name)


def cleanup(run_id: str | None = None) -> list[str]:
    """Remove what killed runs left: their processes, namespaces and pid files.

    With ``run_id``, that run (even if its emulator still lives); without, every run whose
    emulator is no longer alive. Returns the namespaces removed.
    """
    removed: list[str] = []
    runs: dict[str, list[str]] = {}
    for name in list_run_namespaces(run_id):
        runs.setdefault(_run_of(name), []).append(name)
    if RUN_DIR.is_dir():
        for pidfile in RUN_DIR.glob("*.pid"):
            runs.setdefault(pidfile.stem, [])
    for run, names in sorted(runs.items()):
        if run_id is not None and run != run_id:
            continue
        owner = _owner(run)
        if run_id is None and owner is not None and process_alive(owner):
            continue
        for name in names:
            remove_namespace(name)
            removed.append(name)
        with contextlib.suppress(FileNotFoundError):
            (RUN_DIR / f"{run}.pid").unlink()
        shutil.rmtree(RUN_DIR / run, ignore_errors=True)
    with contextlib.suppress(OSError):  # only when no other run is using it
        RUN_DIR.rmdir()
    return removed


def _netns_socket(name: str, family: int, kind: int) -> socket.socket:
    with in_netns(name):
        return socket.socket(family, kind)


def validate_link_impairments(loss: float, delay_ms: float) -> None:
    """:class:`InputError` unless ``0 <= loss < 1`` and ``0 <= delay_ms <= 10 s``."""
    if not 0.0 <= loss < 1.0:  # also rejects NaN
        raise InputError("link-loss", loss, "a frame loss probability 0 <= P < 1")
    if not 0.0 <= delay_ms <= MAX_LINK_DELAY_MS:
        raise InputError("link-delay-ms", delay_ms, f"a delay 0-{MAX_LINK_DELAY_MS:g} ms")


# ============================================================================ the run
@dataclass
class _Flow:
    flow: int
    src: int
    dst: int
    times: np.ndarray
    sock: socket.socket | None = None


@dataclass
class Emulation:
    """One emulated run (a context manager: entering builds it, leaving removes it).

    ``links`` overrides the mobility-derived links (tests use :func:`scheduled_links`).
    """

    config: SimulationConfig
    run_id: str = field(default_factory=default_run_id)
    links: LinkSchedule | None = None
    pcap: Path | None = None
    link_interval_s: float = 0.1
    #: 0: an ordinary process; 1-99: the emulator (every router) runs under SCHED_RR with
    #: this priority while the run lasts.
    realtime_priority: int = 0
    #: Probability that a link loses a frame (each frame, each receiver, independently).
    link_loss: float = 0.0
    #: Delay of every frame on every link, ms (tc netem).
    link_delay_ms: float = 0.0
    log: Callable[[str], None] = lambda line: None
    mobility: NodeMobility | None = field(default=None, init=False)
    link_updates: int = field(default=0, init=False)
    link_update_late_s: list[float] = field(default_factory=list, init=False)
    #: After :meth:`run`: ``(uid, created s, received s, hop path)`` of each delivered CBR
    #: packet (times since the start, path from the nodes' records, [] if unknown).
    deliveries: list[tuple[int, float, float, list[int]]] = field(default_factory=list, init=False)
    #: Wall-clock (``time.time()``) instant of the run's time 0 (for reading a capture).
    t0_wall: float | None = field(default=None, init=False)
    _planes: list[TunDataPlane] = field(default_factory=list, init=False)
    _drivers: list[LiveDriver] = field(default_factory=list, init=False)
    _capture: subprocess.Popen | None = field(default=None, init=False)
    _current: frozenset[Pair] | None = field(default=None, init=False)
    _closed: bool = field(default=False, init=False)
    _old_sigterm: Any = field(default=signal.SIG_DFL, init=False)

    # ---------------------------------------------------------------- names
    @property
    def medium_ns(self) -> str:
        return f"{NS_MARK}{self.run_id}-m"

    def node_ns(self, node: int) -> str:
        """Name of node ``node``'s network namespace."""
        return f"{NS_MARK}{self.run_id}-{node}"

    @property
    def run_dir(self) -> Path:
        return RUN_DIR / self.run_id

    # ---------------------------------------------------------------- build
    def __enter__(self) -> Emulation:
        validate_run_id(self.run_id)
        validate_link_impairments(self.link_loss, self.link_delay_ms)
        if self.config.nodes > MAX_NODES:
            raise InputError("nodes", self.config.nodes, f"at most {MAX_NODES} emulated nodes")
        if list_run_namespaces(self.run_id):
            raise InputError("prefix", self.run_id, "a run id not in use (or run --cleanup)")
        if threading.current_thread() is threading.main_thread():
            # SIGTERM during setup or teardown must still end in close(), not kill us
            self._old_sigterm = signal.signal(signal.SIGTERM, _terminated)
        cfg = self.config
        if self.links is None:
            area = (0.0, cfg.area.width_m, 0.0, cfg.area.height_m)
            rng = np.random.default_rng(_seed_streams(cfg.seed)["mobility"])
            self.mobility = mobility_registry.build(
                cfg.mobility.model, cfg.nodes, area, cfg.duration_s, rng, **cfg.mobility.params
            )
            self.links = range_links(self.mobility, cfg.channel.range_m, cfg.duration_s)
        RUN_DIR.mkdir(parents=True, exist_ok=True)
        (RUN_DIR / f"{self.run_id}.pid").write_text(f"{os.getpid()}\n")
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            self._build_medium()
            self._apply_links(self.links(0.0))
            if self.pcap is not None:
                self._start_capture()
            self._open_routers()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _build_medium(self) -> None:
        # iproute2 in batch mode (one process per namespace): it resolves the /run/netns
        # names itself; pyroute2's netns helpers race with it on the /run/netns mounts.
        n = self.config.nodes
        _ip_netns("add", self.medium_ns)
        for i in range(n):
            _ip_netns("add", self.node_ns(i))
        medium = ["link add br0 type bridge", "link set br0 up"]
        for i in range(n):
            medium += [
                f"link add p{i} type veth peer name eth0 netns {self.node_ns(i)}",
                f"link set p{i} master br0 up",
            ]
        _ip_batch(self.medium_ns, medium)
        for i in range(n):
            _ip_batch(
                self.node_ns(i),
                [
                    "link set lo up",
                    f"link set eth0 address {node_mac(i)}",
                    f"addr add {node_to_ipv4(i)}/32 dev eth0",
                    "link set eth0 up",
                ],
            )
        ruleset = (
            f"table bridge {NFT_TABLE} {{\n"
            "  set links { type ifname . ifname; }\n"
            "  chain forward {\n"
            "    type filter hook forward priority 0; policy drop;\n"
            f"    iifname . oifname @links {self._loss_match()}accept\n"
            "  }\n"
            "}\n"
        )
        self._nft(ruleset)
        if self.link_delay_ms > 0:
            self._add_netem(n)

    #: Resolution of the loss probability in the nftables match (one part in a million).
    _LOSS_SCALE = 1_000_000

    def _loss_match(self) -> str:
        """nftables expression that passes a frame with probability ``1 - link_loss``."""
        if self.link_loss <= 0:
            return ""
        threshold = round(self.link_loss * self._LOSS_SCALE)
        return f"numgen random mod {self._LOSS_SCALE} >= {threshold} "

    def _add_netem(self, n: int) -> None:
        if shutil.which("tc") is None:
            raise InputError("link-delay-ms", self.link_delay_ms, "0 (tc is not installed)")
        delay = f"{self.link_delay_ms:g}ms"
        for i in range(n):
            done = subprocess.run(
                ["tc", "-n", self.medium_ns, "qdisc", "add", "dev", f"p{i}", "root", "netem",
                 "delay", delay, "limit", "10000"],
                capture_output=True, text=True,
            )  # fmt: skip
            if done.returncode != 0:
                raise InputError(
                    "link-delay-ms",
                    self.link_delay_ms,
                    f"0 (tc netem failed: {done.stderr.strip()}; is sch_netem available?)",
                )

    def _nft(self, script: str) -> None:
        done = subprocess.run(
            ["ip", "netns", "exec", self.medium_ns, "nft", "-f", "-"],
            input=script,
            text=True,
            capture_output=True,
            check=False,
        )
        if done.returncode != 0:
            raise EmulationError(f"nft failed: {done.stderr.strip()}")

    def _links_script(self, links: frozenset[Pair]) -> str:
        lines = [f"flush set bridge {NFT_TABLE} links"]
        if links:
            elems = ", ".join(f'"p{a}" . "p{b}", "p{b}" . "p{a}"' for a, b in sorted(links))
            lines.append(f"add element bridge {NFT_TABLE} links {{ {elems} }}")
        return "\n".join(lines) + "\n"

    def _apply_links(self, links: frozenset[Pair]) -> None:
        if links != self._current:
            self._nft(self._links_script(links))
            self._current = links
            self.link_updates += 1

    async def _apply_links_async(self, links: frozenset[Pair]) -> None:
        if links == self._current:
            return
        proc = await asyncio.create_subprocess_exec(
            "ip",
            "netns",
            "exec",
            self.medium_ns,
            "nft",
            "-f",
            "-",
            stdin=asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.PIPE,
        )
        _, err = await proc.communicate(self._links_script(links).encode())
        if proc.returncode != 0:
            raise EmulationError(f"nft failed: {err.decode().strip()}")
        self._current = links
        self.link_updates += 1

    def _start_capture(self) -> None:
        dumpcap = shutil.which("dumpcap")
        if dumpcap is None:
            raise InputError("pcap", str(self.pcap), "dumpcap installed (package tshark)")
        assert self.pcap is not None
        self.pcap.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.run_dir / "capture.pcapng"
        cmd = ["ip", "netns", "exec", self.medium_ns, dumpcap, "-q", "-w", str(tmp)]
        for i in range(self.config.nodes):
            cmd += ["-i", f"p{i}", "-f", f"ether src {node_mac(i)}"]
        self._capture = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        deadline = time.monotonic() + 20.0
        while not (tmp.exists() and tmp.stat().st_size > 0):
            if self._capture.poll() is not None:
                err = self._capture.stderr.read().decode() if self._capture.stderr else ""
                raise EmulationError(f"dumpcap failed: {err.strip()}")
            if time.monotonic() > deadline:
                raise EmulationError("dumpcap did not start within 20 s")
            time.sleep(0.05)
        time.sleep(0.3)  # dumpcap writes the header before every interface is open

    def _open_routers(self) -> None:
        """One router, driver and TUN data plane per node, their sockets and TUN device
        created inside the node's namespace (started later, on the run's loop)."""
        cfg = self.config
        factory = protocol_registry.get(cfg.protocol.name)
        seeds = _seed_streams(cfg.seed)["jitter"].spawn(cfg.nodes)
        for i in range(cfg.nodes):
            plane = TunDataPlane(i, "eth0", netns=self.node_ns(i))
            plane.open()
            self._planes.append(plane)
            driver = LiveDriver(
                factory(i, cfg.protocol.params or None),
                "eth0",
                plane,
                np.random.default_rng(seeds[i]),
                cfg.link.jitter_max_s,
                cfg.traffic.port,
                on_route_change=functools.partial(_log_route_change, i),
                netns=self.node_ns(i),
            )
            driver.open()
            self._drivers.append(driver)
        self.log(f"{cfg.nodes} routers up in namespaces {self.node_ns(0)}..")

    # ---------------------------------------------------------------- run
    def run(self, duration_s: float | None = None) -> dict[str, Any]:
        """Run for ``duration_s`` (default ``config.duration_s``) seconds of wall-clock time
        and return the metrics. SIGINT/SIGTERM stop the run early (KeyboardInterrupt /
        :class:`EmulationError` after everything is removed); so does the failure of a
        node's router (:class:`EmulationError`)."""
        seconds = self.config.duration_s if duration_s is None else duration_s
        try:
            with frozen_heap():
                if not self.realtime_priority:
                    return asyncio.run(self._run(seconds))
                policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
                os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(self.realtime_priority))
                try:
                    return asyncio.run(self._run(seconds))
                finally:
                    os.sched_setscheduler(0, policy, param)
        except _Stopped as stopped:
            # teardown after the loop: pyroute2's netlink calls run a loop of their own
            self.close()
            if stopped.reason == "SIGINT":
                raise KeyboardInterrupt from None
            if stopped.reason == "SIGTERM":
                raise EmulationError("stopped by SIGTERM") from None
            raise EmulationError(stopped.reason) from None

    async def _run(self, duration_s: float) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        why: list[str] = []

        def on_signal(name: str) -> None:
            why.append(name)
            stop.set()

        def on_failure(node: int, exc: BaseException) -> None:
            why.append(f"node {node} router failed: {exc!r}")
            stop.set()

        before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
        loop.add_signal_handler(signal.SIGINT, on_signal, "SIGINT")
        loop.add_signal_handler(signal.SIGTERM, on_signal, "SIGTERM")
        cfg = self.config
        flows = self._flows(duration_s)
        received: dict[int, tuple[float, int]] = {}
        generated: list[tuple[int, int, int, int, float]] = []
        sinks = self._open_sinks(flows, received, loop)
        # the routers start at seeded random instants in the START_SPREAD_S before time 0
        spread_rng = np.random.default_rng(_seed_streams(cfg.seed)["start"])
        boot = time.monotonic()
        starts = [
            loop.call_at(boot + offset, driver.start, loop, lambda exc, i=i: on_failure(i, exc))
            for i, (driver, offset) in enumerate(
                zip(self._drivers, spread_rng.uniform(0.0, START_SPREAD_S, cfg.nodes), strict=True)
            )
        ]
        t0 = boot + START_SPREAD_S
        self.t0_wall = time.time() + START_SPREAD_S
        uid = [0]
        for f in flows:
            f.sock = _netns_socket(self.node_ns(f.src), socket.AF_INET, socket.SOCK_DGRAM)
            f.sock.setsockopt(socket.IPPROTO_IP, socket.IP_TTL, cfg.traffic.ttl)
            f.sock.setblocking(False)
            for seq, t in enumerate(f.times.tolist()):
                loop.call_at(t0 + t, self._send_cbr, f, seq, uid, generated, t0)
        wall0 = time.perf_counter()
        try:
            await self._tick_links(t0, duration_s, stop)
        finally:
            for handle in starts:  # a signal during the spread: some never started
                handle.cancel()
            for driver in self._drivers:
                driver.stop()
            for f in flows:
                if f.sock is not None:
                    f.sock.close()
            for s in sinks:
                loop.remove_reader(s.fileno())
                s.close()
            for sig, handler in before.items():  # asyncio resets them to the defaults
                loop.remove_signal_handler(sig)
                signal.signal(sig, handler)
        wall_s = time.perf_counter() - wall0
        if why:
            raise _Stopped(why[0])
        reports = [driver.summary() for driver in self._drivers]
        return self._metrics(generated, received, reports, t0, wall_s, duration_s)

    def _flows(self, duration_s: float) -> list[_Flow]:
        cfg = self.config
        rng = np.random.default_rng(_seed_streams(cfg.seed)["traffic"])
        stop = min(cfg.traffic_stop_s, duration_s)
        times = generation_times(cfg.traffic.start_s, stop, cfg.traffic.rate_pps)
        return [_Flow(k, s, d, times) for k, (s, d) in enumerate(flow_pairs(cfg, rng))]

    def _open_sinks(self, flows, received, loop) -> list[socket.socket]:
        port = self.config.traffic.port
        sinks = []
        for dst in sorted({f.dst for f in flows}):
            s = _netns_socket(self.node_ns(dst), socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.IPPROTO_IP, IP_RECVTTL, 1)
            s.bind(("0.0.0.0", port))
            s.setblocking(False)
            loop.add_reader(s.fileno(), self._on_sink, s, received)
            sinks.append(s)
        return sinks

    @staticmethod
    def _on_sink(sock: socket.socket, received: dict[int, tuple[float, int]]) -> None:
        while True:
            try:
                data, anc, _, _ = sock.recvmsg(65535, 64)
            except BlockingIOError:
                return
            head = cbr_header(data)
            if head is None:
                continue
            ttl = next((struct.unpack("i", d[:4])[0] for lv, k, d in anc if k == socket.IP_TTL), 0)
            received.setdefault(head[2], (time.monotonic(), ttl))

    def _send_cbr(self, f: _Flow, seq: int, uid: list[int], generated, t0: float) -> None:
        u = uid[0]
        uid[0] += 1
        now = time.monotonic()
        generated.append((u, f.flow, f.src, f.dst, now - t0))
        payload = cbr_payload(f.flow, seq, u, self.config.traffic.size_bytes)
        assert f.sock is not None
        with contextlib.suppress(BlockingIOError):
            f.sock.sendto(payload, (node_to_ipv4(f.dst), self.config.traffic.port))

    async def _tick_links(self, t0: float, duration_s: float, stop: asyncio.Event) -> None:
        assert self.links is not None
        k = 0
        while not stop.is_set():
            k += 1
            due = t0 + k * self.link_interval_s
            if due > t0 + duration_s:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(
                        stop.wait(), max(0.0, t0 + duration_s - time.monotonic())
                    )
                return
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), max(0.0, due - time.monotonic()))
            if stop.is_set():
                return
            self.link_update_late_s.append(time.monotonic() - due)
            await self._apply_links_async(self.links(time.monotonic() - t0))

    # ---------------------------------------------------------------- stop and measure
    def _metrics(self, generated, received, reports, t0, wall_s, duration_s) -> dict[str, Any]:
        cfg = self.config
        metrics = MetricsCollector(record_paths=True)
        paths: dict[int, list[int]] = {}
        first_tx: dict[int, float] = {}
        dropped: dict[int, tuple[str, int]] = {}
        for rep in reports:
            paths.update({int(k): v for k, v in rep["delivered_paths"].items()})
            first_tx.update({int(k): v - t0 for k, v in rep["first_tx"].items()})
            for k, reason in rep["dropped"].items():
                dropped[int(k)] = (reason, rep["address"])
            metrics.control_tx += rep["counters"].get("control_tx", 0)
            metrics.control_bytes += rep["counters"].get("control_bytes", 0)
            metrics.data_tx += rep["counters"].get("data_tx", 0)
        for uid, flow, src, dst, created in generated:
            packet = DataPacket(uid, src, dst, cfg.traffic.size_bytes, created, flow=flow)
            metrics.generate(packet)
            if uid in received:
                t_rx, _ttl = received[uid]
                path = paths.get(uid, [])
                for a, b in zip(path, path[1:], strict=False):
                    metrics.hop(packet, a, b, t_rx - t0)
                if uid in first_tx:
                    metrics.first_transmission(uid, first_tx[uid])
                metrics.deliver(packet, dst, t_rx - t0)
                self.deliveries.append((uid, created, t_rx - t0, path))
            elif uid in dropped:
                reason, node = dropped[uid]
                metrics.drop(packet, reason, node, duration_s)
        reach = None
        if generated and self.mobility is not None:
            gen = np.array([g[4] for g in generated])
            reach = reachability(
                lambda t: self.mobility.positions(min(t, cfg.duration_s)),
                gen,
                np.array([g[2] for g in generated]),
                np.array([g[3] for g in generated]),
                cfg.channel.range_m,
            )
        out = metrics.summary(reach)
        router: dict[str, int] = {}
        for rep in reports:
            for key, value in rep["router"].items():
                router[key] = router.get(key, 0) + value
        out["route_discoveries"] = int(router.get("route_discoveries", 0))
        out["router"] = dict(sorted(router.items()))
        late = [r["timer_late_ms_max"] for r in reports if r["timer_late_ms_max"] is not None]
        p99 = [r["timer_late_ms_p99"] for r in reports if r["timer_late_ms_p99"] is not None]
        link_late = np.array(self.link_update_late_s) * 1e3
        out["live"] = {
            "timers_fired": int(sum(r["timers_fired"] for r in reports)),
            "timer_late_ms_max": max(late) if late else None,
            "timer_late_ms_p99_worst_node": max(p99) if p99 else None,
            **_pooled_lateness_ms([d.timer_lateness_s for d in self._drivers]),
            "link_updates": self.link_updates,
            "link_tick_late_ms_max": float(link_late.max()) if link_late.size else None,
            "ttl_hops_agree": all(
                received[u][1] == cfg.traffic.ttl - (len(paths[u]) - 2)
                for u in received
                if u in paths
            ),
        }
        out["wall_s"] = wall_s
        out["nodes"] = cfg.nodes
        out["duration_s"] = duration_s
        out["protocol"] = cfg.protocol.name
        out["mobility"] = cfg.mobility.model if self.mobility is not None else "schedule"
        out["channel"] = "unit-disk" if self.mobility is not None else "schedule"
        out["seed"] = cfg.seed
        out["run_id"] = self.run_id
        return out

    # ---------------------------------------------------------------- teardown
    def close(self) -> None:
        """Stop every process and delete every namespace of the run (idempotent)."""
        if self._closed:
            return
        self._closed = True
        in_main = threading.current_thread() is threading.main_thread()
        if in_main:  # a second signal must not cut the teardown short
            old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            self._teardown()
        finally:
            if in_main:
                signal.signal(signal.SIGINT, old_int)
                signal.signal(signal.SIGTERM, self._old_sigterm)

    def _teardown(self) -> None:
        for driver in self._drivers:
            driver.stop()
        for plane in self._planes:  # before the namespaces go: it closes inside its own
            plane.close()
        if self._capture is not None:
            if self._capture.poll() is None:
                # libpcap hands dumpcap its packets in blocks retired after a read timeout
                # (250 ms), and SIGTERM drops a block not yet retired: with every sender
                # stopped, wait for the last one, or the final frames miss the capture
                time.sleep(CAPTURE_DRAIN_S)
                self._capture.send_signal(signal.SIGTERM)
                try:
                    self._capture.wait(timeout=10.0)
                except subprocess.TimeoutExpired:
                    self._capture.kill()
                    self._capture.wait()
            tmp = self.run_dir / "capture.pcapng"
            if tmp.exists() and self.pcap is not None:
                shutil.copyfile(tmp, self.pcap)
        cleanup(self.run_id)


class _Stopped(Exception):
    """The run's loop ended early: ``reason`` is ``SIGINT``, ``SIGTERM`` or the failure."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _pooled_lateness_ms(per_node: list[list[float]]) -> dict[str, float | None]:
    """Median and 99th percentile (ms) of every timer firing of every node together."""
    late: np.ndarray = (
        np.concatenate([np.asarray(x, dtype=float) for x in per_node]) * 1e3
        if per_node
        else np.zeros(0)
    )
    if not late.size:
        return {"timer_late_ms_p50": None, "timer_late_ms_p99": None}
    p50, p99 = np.percentile(late, [50, 99])
    return {"timer_late_ms_p50": float(p50), "timer_late_ms_p99": float(p99)}


def _seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """Independent seed sequences of a run: mobility, traffic pairs, per-node jitter (the
    nodes' jitter generators are seeded with the children of ``jitter``), router start
    times. (Children of one ``SeedSequence`` do not depend on how many are spawned.)"""
    names = ("mobility", "traffic", "jitter", "start")
    return dict(zip(names, np.random.SeedSequence(seed).spawn(len(names)), strict=True))


def _terminated(signum: int, frame: object) -> None:
    raise EmulationError("stopped by SIGTERM")
