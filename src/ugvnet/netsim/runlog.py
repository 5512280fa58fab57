"""What a run looked like, for the animated view: a recorder and the saved-run document.

:class:`RunRecorder` is an optional observer of one :func:`~ugvnet.netsim.simulation.simulate`
call (off by default; nothing is recorded and nothing costs when it is not passed). It
watches two narrow points:

- the frame tap the pcap writer uses (:meth:`RunRecorder.record`, called once per frame put
  on the air, retries excluded): control frames keep their AODV bytes, data frames the
  packet uid and whether the router forwarded it *locally* (LocPred's
  ``locpred_local_hops`` header counter grew on this hop);
- a periodic service step (:meth:`RunRecorder.step`, the :mod:`~ugvnet.netsim.services`
  contract) that reads the routers without changing them: every ``route_period_s`` the
  next hop of each node towards each flow's destination (-> each flow's route), and every
  ``table_period_s`` each node's valid routes, neighbours and discovery-buffer length.

:func:`saved_run` then joins the recorder with the :class:`~ugvnet.netsim.simulation.RunResult`
(positions from the segment table, data hops from ``RunResult.paths``, drops) into one
JSON-able document whose layout ``docs/view.md`` describes; :mod:`ugvnet.view` reads it and
knows nothing of the simulator. Link breaks are derived, not hooked: a data frame whose hop
never appears in ``RunResult.paths`` was given up by the link layer (LinkFailure).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ugvnet.mobility.ns2_trace import mobility_segments
from ugvnet.netsim.frame import CONTROL, DATA
from ugvnet.netsim.services import NodeService
from ugvnet.routing.base import BROADCAST, Event, Router

if TYPE_CHECKING:
    from ugvnet.netsim.simulation import RunResult

#: Control-message kinds in the document (index = code; RFC 3561 types, Hello split off).
CONTROL_KINDS = ("hello", "rreq", "rrep", "rerr", "rrep-ack", "other")
_TYPE_TO_KIND = {1: 1, 2: 2, 3: 3, 4: 4}
#: Originator IP address in an RREQ (RFC 3561 §5.1: byte offset 16).
_RREQ_ORIG = struct.Struct(">I")
#: Positions are kept where linear interpolation between kept keyframes is off by more.
POSITION_TOLERANCE_M = 0.25
#: A data frame whose hop is not in the paths within this time was given up (LinkFailure):
#: 7 attempts with backoffs of at most 1023 slots of 20 us stay well below it.
_RETRY_HORIZON_S = 0.5


class FrameSink(Protocol):
    """What the link layer calls for every frame it puts on the air (the pcap writer too)."""

    def record(self, t_s: float, frame: Any) -> None: ...


class _Tee:
    """Hands every frame to two sinks (the pcap writer and a recorder)."""

    __slots__ = ("first", "second")

    def __init__(self, first: FrameSink, second: FrameSink) -> None:
        self.first = first
        self.second = second

    def record(self, t_s: float, frame: Any) -> None:
        self.first.record(t_s, frame)
        self.second.record(t_s, frame)


def frame_tap(pcap: FrameSink | None, recorder: FrameSink | None) -> Any:
    """The one object the link layer records frames to: either sink, both, or None."""
    if pcap is None or recorder is None:
        return recorder if pcap is None else pcap
    return _Tee(pcap, recorder)


class RunRecorder(NodeService):
    """Records frames and samples the routers of one run (see the module docstring).

    Parameters
    ----------
    route_period_s:
        Seconds between samples of each flow's route (a power of two keeps sample times
        exact in binary, so a sample at 60 s is taken at 60 s).
    table_period_s:
        Seconds between samples of every node's table for the tooltips (a multiple of
        ``route_period_s``).
    """

    name = "run-recorder"

    def __init__(self, route_period_s: float = 0.25, table_period_s: float = 2.0) -> None:
        self.period_s = float(route_period_s)
        self.start_s = 0.0
        self._table_every = max(1, round(table_period_s / route_period_s))
        self._steps = 0
        self.routers: Sequence[Router] = ()
        self.flows: list[tuple[int, int]] = []
        # (t_s, sender, next_hop, ttl, payload) per control frame
        self.control: list[tuple[float, int, int, int, bytes]] = []
        # (t_s, sender, next_hop, uid, local-forward counter) per data frame
        self.data: list[tuple[float, int, int, int, int]] = []
        # flow -> [(t_s, route)] at each change; route = nodes from the source on
        self.routes: list[list[tuple[float, tuple[int, ...]]]] = []
        # node -> [(t_s, rows, neighbours, buffered)] at each change
        self.tables: list[list[tuple[float, tuple, tuple, int]]] = []

    @property
    def samples(self) -> int:
        """Samples taken so far: the kernel events this recorder added to the run (each
        sample is one scheduled event; it schedules nothing else)."""
        return self._steps

    def bind(self, routers: Sequence[Router], flows: Sequence[tuple[int, int]]) -> None:
        """The run's routers (read, never changed) and its (src, dst) flows."""
        self.routers = routers
        self.flows = [(int(s), int(d)) for s, d in flows]
        self.routes = [[] for _ in self.flows]
        self.tables = [[] for _ in routers]
        self._readers = [_TableReaders.of(r) for r in routers]

    # ------------------------------------------------------------------ frame tap
    def record(self, t_s: float, frame: Any) -> None:
        """One frame put on the air at ``t_s`` (first attempt only)."""
        kind = frame.kind
        if kind == CONTROL:
            self.control.append((t_s, frame.sender, frame.next_hop, frame.ttl, frame.payload))
        elif kind == DATA:  # ARP frames (optional ARP) are not routing traffic: not shown
            packet = frame.packet
            self.data.append((t_s, frame.sender, frame.next_hop, packet.uid, packet.local_hops))

    # ------------------------------------------------------------------ sampling
    def step(
        self, now_s: float, positions_m: np.ndarray, velocities_mps: np.ndarray
    ) -> Iterable[tuple[int, Event]]:
        """Sample the flows' routes (and every ``table_period_s`` the tables); no events."""
        routers = self.routers
        for flow, (src, dst) in enumerate(self.flows):
            route = [src]
            node = src
            while node != dst and len(route) <= len(routers):
                entry = _peek(routers[node], dst, now_s)
                if entry is None or entry.next_hop in route:
                    break
                node = entry.next_hop
                route.append(node)
            history = self.routes[flow]
            key = tuple(route)
            if not history or history[-1][1] != key:
                history.append((now_s, key))
        if self._steps % self._table_every == 0:
            for node, readers in enumerate(self._readers):
                state = _table_state(readers, now_s)
                table_history = self.tables[node]
                if not table_history or table_history[-1][1:] != state:
                    table_history.append((now_s, *state))
        self._steps += 1
        return ()


def _peek(router: Router, dst: int, now_s: float) -> Any:
    routes = getattr(router, "routes", None)
    return routes.peek_valid(dst, now_s) if routes is not None else None


class _TableReaders:
    """The read-only accessors of one router that the tooltips need (None: not kept)."""

    __slots__ = ("routes", "neighbours", "contact", "buffered")

    def __init__(self, routes: Any, neighbours: Any, contact: Any, buffered: Any) -> None:
        self.routes, self.neighbours, self.contact, self.buffered = (
            routes,
            neighbours,
            contact,
            buffered,
        )

    @classmethod
    def of(cls, router: Router) -> _TableReaders:
        routes = getattr(router, "routes", None)
        contacts = getattr(router, "contacts", None)
        return cls(
            routes.valid_snapshot if routes is not None else None,
            getattr(router, "current_neighbours", None),
            contacts.contact if contacts is not None else None,
            getattr(router, "buffered", None),
        )


def _table_state(readers: _TableReaders, now_s: float) -> tuple[tuple, tuple, int]:
    """(rows, neighbours, buffered) of one router. Rows are the valid multi-hop routes
    ``(dest, next hop, hops)``; the one-hop routes are the neighbours, listed as
    ``(neighbour, contact samples)`` (-1 when the protocol keeps no contact times)."""
    rows: tuple = ()
    if readers.routes is not None:
        rows = tuple(
            (e.dest, e.next_hop, e.hop_count) for e in readers.routes(now_s) if e.hop_count > 1
        )
    heard = readers.neighbours(now_s) if readers.neighbours is not None else {}
    contact = readers.contact
    neighbours = tuple((n, contact(n)) for n in heard) if contact else tuple((n, -1) for n in heard)
    return rows, neighbours, readers.buffered() if readers.buffered is not None else 0


# ---------------------------------------------------------------------- the document
def saved_run(result: RunResult, recorder: RunRecorder | None) -> dict[str, Any]:
    """The JSON-able document of one run (layout in docs/view.md).

    Without a recorder the document still has the motion, data hops, breaks and drops;
    control traffic, routes and tables need one.
    """
    cfg = result.config
    duration = float(cfg.duration_s)
    gen = result.generated
    uid_flow = {g[0]: g[1] for g in gen}
    hops = sorted((t, s, r, uid) for uid, path in result.paths.items() for (t, s, r) in path)
    dst_of = {g[0]: g[3] for g in gen}
    delivered = {}
    for t, _s, r, uid in hops:
        if uid in result.delivered_uids and r == dst_of[uid] and uid not in delivered:
            delivered[uid] = t
    doc: dict[str, Any] = {
        "meta": {
            "protocol": cfg.protocol.name,
            "nodes": cfg.nodes,
            "width_m": cfg.area.width_m,
            "height_m": cfg.area.height_m,
            "duration_s": duration,
            "range_m": float(result.channel.range_m),
            "channel": cfg.channel.model,
            "mobility": cfg.mobility.model,
            "seed": cfg.seed,
            "flows": [list(f) for f in result.flows],
            "metrics": {
                k: result.metrics.get(k)
                for k in ("pdr", "sent", "received", "control_packets", "route_discoveries")
            },
        },
        "positions": _keyframes(result),
        "stations": _stations(result),
        "generated": _times([g[4] for g in gen]),
        "delivered": _times(sorted(delivered.values())),
        "hops": _columns(
            [(t, s, r, uid, uid_flow.get(uid, -1)) for t, s, r, uid in hops],
            ("t", "from", "to", "uid", "flow"),
        ),
        "drops": _columns(
            sorted(result.drop_events),
            ("t", "node", "uid", "reason"),
        ),
    }
    if recorder is None:
        return doc
    doc["control_kinds"] = list(CONTROL_KINDS)
    control, estimates = _control(recorder.control)
    doc["control"] = control
    doc["estimates"] = estimates
    doc["breaks"], doc["local_forwards"] = _breaks_and_local(recorder.data, result.paths)
    doc["routes"] = [
        {"t": _times([t for t, _ in h]), "path": [list(p) for _, p in h]} for h in recorder.routes
    ]
    doc["tables"] = [
        {
            "t": _times([t for t, *_ in h]),
            "rows": [rows for _, rows, _, _ in h],
            "neighbours": [nb for _, _, nb, _ in h],
            "buffered": [b for *_, b in h],
        }
        for h in recorder.tables
    ]
    return doc


def _times(values: list[float]) -> list[float]:
    """Times to 10 us in the document (hops of one packet are ~1 ms apart)."""
    return np.round(np.asarray(values, dtype=float), 5).tolist()


def _columns(
    rows: list[tuple], names: tuple[str, ...], metres: tuple[str, ...] = ()
) -> dict[str, list]:
    """Rows to named columns; column ``t`` rounded as :func:`_times`, ``metres`` to 1 cm."""
    cols = [list(c) for c in zip(*rows, strict=True)] if rows else [[] for _ in names]
    out = dict(zip(names, cols, strict=True))
    if out.get("t"):
        out["t"] = _times(out["t"])
    for name in metres:
        if out[name]:
            out[name] = np.round(np.asarray(out[name], dtype=float), 2).tolist()
    return out


def _keyframes(result: RunResult) -> list[dict[str, list[float]]]:
    """Per node ``{"t", "x", "y"}``: the motion's breakpoints over [0, duration] (exact for
    the piecewise-linear position table the simulator uses), thinned where dropping a point
    moves the interpolated track by at most :data:`POSITION_TOLERANCE_M`."""
    cfg = result.config
    duration = float(cfg.duration_s)
    seg = mobility_segments(result.mobility, duration, cfg.mobility.sample_step_s)
    node = np.asarray(seg.node, dtype=np.int64)
    start = np.asarray(seg.start_s, dtype=float)
    p0 = np.asarray(seg.start_m, dtype=float)
    vel = np.asarray(seg.velocity_mps, dtype=float)
    t_end = min(duration, float(result.mobility.duration_s))
    out = []
    for i in range(cfg.nodes):
        rows = np.flatnonzero(node == i)
        keep = rows[start[rows] < t_end]
        if keep.size == 0:
            keep = rows[:1]
        t = np.clip(start[keep], 0.0, None)
        pos = p0[keep] + vel[keep] * (t - start[keep])[:, None]
        last = keep[-1]
        t = np.append(t, t_end)
        pos = np.vstack([pos, p0[last] + vel[last] * (t_end - start[last])])
        sel = _simplify(t, pos, POSITION_TOLERANCE_M)
        out.append(
            {
                "t": [round(float(v), 4) for v in t[sel]],
                "x": [round(float(v), 2) for v in pos[sel, 0]],
                "y": [round(float(v), 2) for v in pos[sel, 1]],
            }
        )
    return out


def _simplify(t: np.ndarray, pos: np.ndarray, tol_m: float) -> np.ndarray:
    """Indices of the keyframes to keep (Douglas-Peucker in time: a dropped point is never
    farther than ``tol_m`` from the linear interpolation of its kept neighbours)."""
    n = t.size
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        inner = np.arange(a + 1, b)
        span = t[b] - t[a]
        w = (t[inner] - t[a]) / span if span > 0 else np.zeros(inner.size)
        interp = pos[a] + (pos[b] - pos[a]) * w[:, None]
        err = np.hypot(*(pos[inner] - interp).T)
        worst = int(np.argmax(err))
        if err[worst] > tol_m:
            mid = int(inner[worst])
            keep[mid] = True
            stack.extend(((a, mid), (mid, b)))
    return np.flatnonzero(keep)


def _stations(result: RunResult) -> list[list[float]]:
    """Base-station coordinates when the run used the localization service."""
    from ugvnet.netsim.localization import LocalizationParams, station_layout
    from ugvnet.routing import registry as routing_registry

    cfg = result.config
    params = {s.name: dict(s.params) for s in cfg.services}
    declared = getattr(routing_registry.get(cfg.protocol.name), "required_services", None) or {}
    for name, defaults in declared.items():
        params.setdefault(name, dict(defaults))
    if "localization" not in params:
        return []
    layout = station_layout(
        LocalizationParams(**params["localization"]), cfg.area.width_m, cfg.area.height_m
    )
    return [[round(float(x), 2), round(float(y), 2)] for x, y in np.asarray(layout)]


def _control(
    frames: list[tuple[float, int, int, int, bytes]],
) -> tuple[dict[str, list], dict[str, list]]:
    """Control frames as columns (kind codes of :data:`CONTROL_KINDS`) and the position
    estimates that LocPred-LET Hellos carry (KINEMATIC_STATE extension)."""
    from ugvnet.routing.aodv.messages import decode, ipv4_int_to_node
    from ugvnet.routing.locpred.extensions import KINEMATIC_STATE_TYPE, KinematicState

    rows = []
    est = []
    for t, sender, nxt, ttl, payload in frames:
        kind = _TYPE_TO_KIND.get(payload[0], 5) if payload else 5
        if kind == 2 and nxt == BROADCAST and ttl == 1:  # RFC 3561 §6.9: Hello
            kind = 0
            if len(payload) > 20:  # extensions follow the 20-byte RREP
                for ext in decode(payload).extensions:
                    if ext.type == KINEMATIC_STATE_TYPE:
                        k = KinematicState.decode(ext.data)
                        est.append((t, sender, k.x_m, k.y_m, k.sigma_p_m))
        origin = ipv4_int_to_node(_RREQ_ORIG.unpack_from(payload, 16)[0]) if kind == 1 else -1
        rows.append((t, sender, nxt, kind, origin))
    rows.sort()
    return (
        _columns(rows, ("t", "from", "to", "kind", "origin")),
        _columns(est, ("t", "node", "x", "y", "sigma_m"), metres=("x", "y", "sigma_m")),
    )


def _breaks_and_local(
    data: list[tuple[float, int, int, int, int]],
    paths: dict[int, list[tuple[float, int, int]]],
) -> tuple[dict[str, list], dict[str, list]]:
    """Link breaks (a data frame whose hop never shows in the paths: the link layer gave it
    up after its retries) and local forwards (the LocPred counter grew on this hop)."""
    crossed: dict[tuple[int, int, int], list[float]] = {}
    for uid, path in paths.items():
        for t, s, r in path:
            crossed.setdefault((uid, s, r), []).append(t)
    last_local: dict[int, int] = {}
    breaks = []
    local = []
    for t, s, r, uid, counter in data:
        times = crossed.get((uid, s, r), ())
        if not any(t - 1e-9 <= x <= t + _RETRY_HORIZON_S for x in times):
            breaks.append((t, s, r))
        if counter > last_local.get(uid, 0):
            local.append((t, s, r))
        last_local[uid] = counter
    breaks.sort()
    local.sort()
    return _columns(breaks, ("t", "from", "to")), _columns(local, ("t", "from", "to"))
