"""``ugvnet emulate``: N network namespaces on one emulated medium, links switched by the
mobility model, one real router daemon per node, CBR over real UDP sockets.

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
  MAC ``02:00:0a:00:x:y`` as in the simulator's pcap, and the daemon ``ugvnet node --iface
  eth0`` (its own process; ``dataplane.py`` adds the TUN and policy routes).
- ``/run/ugvnet/RUN.pid`` holds the pid of the emulator, so ``--cleanup`` can tell a run
  whose emulator died (``kill -9``) from one that is running.

CBR: for each flow a UDP socket in the source's namespace sends the simulator's payload
(flow, seq, uid) to the destination's port ``traffic.port`` with IP TTL ``traffic.ttl`` at
``start + k / rate`` (s after all daemons are up); a socket in the destination's namespace
receives them. Metrics are those of ``ugvnet simulate`` (``netsim/metrics.py``), computed
from these real packets plus what each daemon reports on exit (the hop path of every
delivered packet, the source's first transmission of each, drops by reason, control
packets sent).

With ``pcap`` set, ``dumpcap`` captures every frame as it enters the medium from a node
(port ``p<i>``, frames with node i's source MAC), i.e. once per transmission and before
link filtering, as the simulator's pcap records every frame put on the air (pcapng).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ugvnet.errors import InputError
from ugvnet.live.driver import IP_RECVTTL
from ugvnet.live.wire import cbr_header, cbr_payload
from ugvnet.mobility import registry as mobility_registry
from ugvnet.mobility.base import NodeMobility
from ugvnet.netsim.config import SimulationConfig
from ugvnet.netsim.metrics import MetricsCollector, reachability
from ugvnet.netsim.traffic import flow_pairs, generation_times
from ugvnet.routing.aodv.messages import node_to_ipv4, node_to_ipv4_int
from ugvnet.routing.base import DataPacket

NS_MARK = "ugvemu-"
RUN_DIR = Path("/run/ugvnet")
NETNS_DIR = Path("/run/netns")
_RUN_ID = re.compile(r"^[a-z0-9]{1,16}$")
NFT_TABLE = "ugvnet"
#: Seconds a node daemon may take to come up (import, TUN, routes) before the run fails.
READY_TIMEOUT_S = 60.0
#: One daemon process per node: beyond this a host runs out of CPU long before namespaces.
MAX_NODES = 200

Pair = tuple[int, int]
#: Links at time t (s since the start): a set of unordered pairs (a < b) that hear each other.
LinkSchedule = Callable[[float], frozenset[Pair]]


class EmulationError(RuntimeError):
    """The emulation could not go on (a node daemon died, a tool failed)."""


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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
        if run_id is None and owner is not None and _alive(owner):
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


@contextlib.contextmanager
def _in_netns(name: str):
    """Run the block with this thread in network namespace ``name``."""
    from pyroute2 import netns

    netns.pushns(name)
    try:
        yield
    finally:
        netns.popns()


def _netns_socket(name: str, family: int, kind: int) -> socket.socket:
    with _in_netns(name):
        return socket.socket(family, kind)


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
    #: 0: ordinary processes; 1-99: the emulator and every daemon run under SCHED_RR with
    #: this priority (``live.daemon.NodeConfig.realtime_priority``).
    realtime_priority: int = 0
    log: Callable[[str], None] = lambda line: None
    mobility: NodeMobility | None = field(default=None, init=False)
    link_updates: int = field(default=0, init=False)
    link_update_late_s: list[float] = field(default_factory=list, init=False)
    #: After :meth:`run`: ``(uid, created s, received s, hop path)`` of each delivered CBR
    #: packet (times since the start, path from the daemons' reports, [] if unknown).
    deliveries: list[tuple[int, float, float, list[int]]] = field(default_factory=list, init=False)
    #: Wall-clock (``time.time()``) instant of the run's time 0 (for reading a capture).
    t0_wall: float | None = field(default=None, init=False)
    _procs: list[subprocess.Popen] = field(default_factory=list, init=False)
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
            self._start_daemons()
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
            "    iifname . oifname @links accept\n"
            "  }\n"
            "}\n"
        )
        self._nft(ruleset)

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

    def _start_daemons(self) -> None:
        cfg = self.config
        node_toml = self.run_dir / "node.toml"
        node_toml.write_text(
            _toml_node_config(
                cfg.protocol.name,
                cfg.protocol.params,
                cfg.link.jitter_max_s,
                cfg.traffic.port,
                self.realtime_priority,
            )
        )
        seeds = _seed_streams(cfg.seed)["jitter"].spawn(cfg.nodes)
        for i in range(cfg.nodes):
            logfile = (self.run_dir / f"node-{i}.log").open("w")
            cmd = [
                "ip",
                "netns",
                "exec",
                self.node_ns(i),
                sys.executable,
                "-c",
                "from ugvnet.cli.app import main; main()",
                "node",
                "--iface",
                "eth0",
                "--config",
                str(node_toml),
                "--seed",
                str(int(seeds[i].generate_state(1)[0])),
                "--stats-out",
                str(self.run_dir / f"node-{i}.json"),
            ]
            self._procs.append(
                subprocess.Popen(
                    cmd,
                    stdout=logfile,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    start_new_session=True,
                )
            )
            logfile.close()
        deadline = time.monotonic() + READY_TIMEOUT_S
        waiting = set(range(cfg.nodes))
        while waiting:
            for i in sorted(waiting):
                self._check_daemon(i)
                if "listening" in (self.run_dir / f"node-{i}.log").read_text():
                    waiting.discard(i)
            if time.monotonic() > deadline:
                raise EmulationError(
                    f"node daemons {sorted(waiting)} not up in {READY_TIMEOUT_S} s"
                )
            time.sleep(0.05)
        self.log(f"{cfg.nodes} node daemons up in namespaces {self.node_ns(0)}..")

    def _check_daemon(self, i: int) -> None:
        code = self._procs[i].poll()
        if code is not None:
            tail = (self.run_dir / f"node-{i}.log").read_text().strip().splitlines()[-1:]
            raise EmulationError(
                f"node {i} daemon exited with status {code}" + (f": {tail[0]}" if tail else "")
            )

    # ---------------------------------------------------------------- run
    def run(self, duration_s: float | None = None) -> dict[str, Any]:
        """Run for ``duration_s`` (default ``config.duration_s``) seconds of wall-clock time
        and return the metrics. SIGINT/SIGTERM stop the run early (KeyboardInterrupt /
        :class:`EmulationError` after the daemons are stopped)."""
        seconds = self.config.duration_s if duration_s is None else duration_s
        if not self.realtime_priority:
            return asyncio.run(self._run(seconds))
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(self.realtime_priority))
        try:
            return asyncio.run(self._run(seconds))
        finally:
            os.sched_setscheduler(0, policy, param)

    async def _run(self, duration_s: float) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        why: list[str] = []

        def on_signal(name: str) -> None:
            why.append(name)
            stop.set()

        before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
        loop.add_signal_handler(signal.SIGINT, on_signal, "SIGINT")
        loop.add_signal_handler(signal.SIGTERM, on_signal, "SIGTERM")
        cfg = self.config
        flows = self._flows(duration_s)
        received: dict[int, tuple[float, int]] = {}
        generated: list[tuple[int, int, int, int, float]] = []
        sinks = self._open_sinks(flows, received, loop)
        t0 = time.monotonic()
        self.t0_wall = time.time()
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
            self.close()
            if why[0] == "SIGINT":
                raise KeyboardInterrupt
            raise EmulationError(f"stopped by {why[0]}")
        reports = self._stop_daemons()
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
            for i in range(self.config.nodes):
                self._check_daemon(i)
            await self._apply_links_async(self.links(time.monotonic() - t0))

    # ---------------------------------------------------------------- stop and measure
    def _stop_daemons(self) -> list[dict[str, Any]]:
        for p in self._procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 10.0
        for p in self._procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        reports = []
        for i in range(self.config.nodes):
            path = self.run_dir / f"node-{i}.json"
            if not path.exists():
                raise EmulationError(f"node {i} daemon wrote no report")
            reports.append(json.loads(path.read_text()))
        return reports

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
        for p in self._procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self._procs:
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if self._capture is not None:
            if self._capture.poll() is None:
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


def _seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """Independent seed sequences of a run: mobility, traffic pairs, per-node jitter (the
    daemons' seeds are the children of ``jitter``)."""
    names = ("mobility", "traffic", "jitter")
    return dict(zip(names, np.random.SeedSequence(seed).spawn(len(names)), strict=True))


def _terminated(signum: int, frame: object) -> None:
    raise EmulationError("stopped by SIGTERM")


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float | str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise InputError("protocol.params", value, "numbers, strings, booleans or lists of them")


def _toml_node_config(
    protocol: str, params: dict[str, Any], jitter_s: float, port: int, rt_priority: int
) -> str:
    """The node daemons' TOML (``live.daemon.NodeConfig``)."""
    lines = [
        f"jitter_max_s = {_toml_value(jitter_s)}",
        f"cbr_port = {port}",
        f"realtime_priority = {rt_priority}",
        "[protocol]",
    ]
    lines.append(f"name = {_toml_value(protocol)}")
    lines.append("[protocol.params]")
    lines += [f"{k} = {_toml_value(v)}" for k, v in params.items()]
    return "\n".join(lines) + "\n"
