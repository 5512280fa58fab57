r"""ns-2 ``setdest`` mobility traces: write any :class:`NodeMobility`, read one back.

The format is the one BonnMotion writes and ns-3's ``Ns2MobilityHelper`` reads::

    $node_(0) set X_ 150.000000000
    $node_(0) set Y_ 93.500000000
    $node_(0) set Z_ 0.000000000
    $ns_ at 0.000000000 "$node_(0) setdest 1320.250000000 601.000000000 45.000000000"

Semantics (ns-2 ``MobileNode::set_destination``, followed by ns-3): at the given time the node
starts from *wherever it is then* toward (x, y) in a straight line at the given speed (m/s)
and stops on arrival; a later ``setdest`` replaces the current leg from the node's current
position; speed 0 stops the node where it is. ``$ns_ at t "$node_(i) set X_ v"`` (and Y_)
moves the node there at t and stops it. Z is accepted and ignored (motion is 2-D). Lines of
ns-2's own ``setdest`` tool that address ``$god_`` and comments (``#``) are ignored; anything
else is an error. Node positions before their first line are (0, 0), as in ns-2 and ns-3.

Documented bounds (a value outside is refused, naming the file and line): coordinates
within +-:data:`MAX_COORDINATE_M` (10 000 km), event times in [0, :data:`MAX_TIME_S`]
(about 30 years), speeds 0 or in [:data:`MIN_SPEED_MPS`, :data:`MAX_SPEED_MPS`]
(1 um/s to 1000 km/s), node indices below :data:`MAX_NODES`. Inside them every position
is exact to rounding: the segment table holds the trace's legs as they are.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ugvnet.errors import InputError, require
from ugvnet.mobility.base import NodeMobility, SampledMobility
from ugvnet.mobility.piecewise import PiecewiseLinearMobility, SegmentTable
from ugvnet.mobility.static import PinnedMobility, StaticMobility

_NUM = r"(\S+)"  # any token; _number() says why a bad one is not a number
_SET_RE = re.compile(r"^\$node_\((\d+)\)\s+set\s+([XYZ])_\s+" + _NUM + r"$")
_AT_RE = re.compile(r"^\$ns_\s+at\s+" + _NUM + r'\s+"(.*)"$')
_SETDEST_RE = re.compile(
    r"^\$node_\((\d+)\)\s+setdest\s+" + _NUM + r"\s+" + _NUM + r"\s+" + _NUM + r"$"
)
_GOD_RE = re.compile(r"^\$god_\b")

_FMT = "{:.9f}"

MAX_COORDINATE_M = 1e7
MAX_TIME_S = 1e9
MIN_SPEED_MPS = 1e-6
MAX_SPEED_MPS = 1e6
MAX_NODES = 1_000_000
#: Largest trace file read, bytes (a 1000-node, 1-day trace is far smaller).
MAX_TRACE_BYTES = 2 * 1024**3


# --------------------------------------------------------------------------- writing


def mobility_segments(
    mobility: NodeMobility, duration_s: float, sample_interval_s: float = 0.5
) -> SegmentTable:
    """The motion of ``mobility`` over [0, duration_s] as a piecewise-linear segment table.

    Exact for piecewise-linear models (Random Waypoint, traces, static nodes, pinned
    versions of them) and for :class:`SampledMobility` (one segment per sample interval);
    any other model is sampled every ``sample_interval_s`` and linearly interpolated.
    """
    if isinstance(mobility, PiecewiseLinearMobility):
        return mobility.segments
    if isinstance(mobility, StaticMobility):
        n = mobility.n_nodes
        return SegmentTable(np.arange(n), np.zeros(n), mobility.positions(0.0), np.zeros((n, 2)), n)
    if isinstance(mobility, PinnedMobility):
        base = mobility_segments(mobility.base, duration_s, sample_interval_s)
        keep = ~np.isin(base.node, mobility.pinned_index)
        k = mobility.pinned_index.size
        node = np.concatenate([base.node[keep], mobility.pinned_index])
        start = np.concatenate([base.start_s[keep], np.zeros(k)])
        pos = np.concatenate([base.start_m[keep], mobility.pinned_m])
        vel = np.concatenate([base.velocity_mps[keep], np.zeros((k, 2))])
        order = np.lexsort((start, node))
        return SegmentTable(node[order], start[order], pos[order], vel[order], base.n_nodes)
    if isinstance(mobility, SampledMobility):
        times, pos = mobility.times_s, mobility.positions_m
    else:
        require(sample_interval_s > 0, "trace.sample_interval_s", sample_interval_s, "> 0 s")
        steps = int(np.ceil(duration_s / sample_interval_s - 1e-9))
        times = np.minimum(sample_interval_s * np.arange(steps + 1), duration_s)
        pos = np.stack([mobility.positions(float(t)) for t in times])
    n = pos.shape[1]
    if times.size == 1:
        return SegmentTable(np.arange(n), np.zeros(n), pos[0], np.zeros((n, 2)), n)
    vel = np.diff(pos, axis=0) / np.diff(times)[:, None, None]  # (K-1, N, 2)
    vel = np.concatenate([vel, np.zeros((1, n, 2))])  # rest after the last sample
    k = times.size
    return SegmentTable(
        node=np.repeat(np.arange(n), k),
        start_s=np.tile(times, n),
        start_m=np.swapaxes(pos, 0, 1).reshape(-1, 2),
        velocity_mps=np.swapaxes(vel, 0, 1).reshape(-1, 2),
        n_nodes=n,
    )


def format_setdest(
    mobility: NodeMobility, duration_s: float | None = None, sample_interval_s: float = 0.5
) -> str:
    """The ns-2 setdest text for the motion of ``mobility`` over ``[0, duration_s]``.

    Every node gets its X_/Y_/Z_ initial lines, then one ``setdest`` per moving segment (for
    sampled or curved motion: per sample interval), the destination being the segment's end
    (cut at ``duration_s``). Rest segments need no line: an ns-2 node stops on arrival.
    Numbers are written with 9 decimals (1e-9 m, 1e-9 s). Events are sorted by time.
    """
    duration = float(mobility.duration_s if duration_s is None else duration_s)
    require(
        np.isfinite(duration) and duration >= 0,
        "trace.duration_s",
        duration_s,
        "a finite duration >= 0 s (give one for a model without an end)",
    )
    seg = mobility_segments(mobility, duration, sample_interval_s)
    lines: list[str] = []
    first = np.flatnonzero(np.r_[True, seg.node[1:] != seg.node[:-1]])
    for node, i in zip(seg.node[first], first, strict=True):
        x, y = seg.start_m[i]
        lines.append(f"$node_({node}) set X_ {_FMT.format(x)}")
        lines.append(f"$node_({node}) set Y_ {_FMT.format(y)}")
        lines.append(f"$node_({node}) set Z_ {_FMT.format(0.0)}")
    end = np.minimum(seg.end_s(), duration)
    speed = np.hypot(seg.velocity_mps[:, 0], seg.velocity_mps[:, 1])
    moving = (speed > 0) & (seg.start_s < duration) & (end > seg.start_s)
    dest = seg.start_m + seg.velocity_mps * (end - seg.start_s)[:, None]
    order = np.flatnonzero(moving)
    order = order[np.argsort(seg.start_s[order], kind="stable")]
    for i in order:
        lines.append(
            f'$ns_ at {_FMT.format(seg.start_s[i])} "$node_({seg.node[i]}) setdest '
            f'{_FMT.format(dest[i, 0])} {_FMT.format(dest[i, 1])} {_FMT.format(speed[i])}"'
        )
    return "\n".join(lines) + "\n"


def write_setdest(
    path: str | Path,
    mobility: NodeMobility,
    duration_s: float | None = None,
    sample_interval_s: float = 0.5,
) -> None:
    """Write :func:`format_setdest` of ``mobility`` to ``path`` (InputError if unwritable)."""
    text = format_setdest(mobility, duration_s, sample_interval_s)
    try:
        Path(path).write_text(text, encoding="ascii")
    except OSError as exc:
        raise InputError("trace_out", str(path), f"a writable file path ({exc})") from None


# --------------------------------------------------------------------------- reading


class TraceMobility(PiecewiseLinearMobility):
    """Motion replayed from an ns-2 setdest trace, exactly as ns-2 interprets it.

    Build one with :meth:`from_file` or :meth:`from_text`. ``duration_s`` defaults to the
    last event or arrival time in the trace.
    """

    source: str = "<text>"

    @classmethod
    def from_file(
        cls, path: str | Path, n_nodes: int | None = None, duration_s: float | None = None
    ) -> TraceMobility:
        """Parse the trace file at ``path``; InputError names the file and line on error."""
        p = Path(path)
        try:
            if p.stat().st_size > MAX_TRACE_BYTES:
                raise InputError(
                    "mobility.path", str(p), f"a trace of at most {MAX_TRACE_BYTES} bytes"
                )
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(
                "mobility.path",
                str(p),
                f"an existing, readable ns-2 setdest trace ({exc.strerror})",
            ) from None
        except UnicodeDecodeError:
            raise InputError(
                "mobility.path", str(p), "an ns-2 setdest trace (a text file; this one is binary)"
            ) from None
        return cls.from_text(text, source=str(p), n_nodes=n_nodes, duration_s=duration_s)

    @classmethod
    def from_text(
        cls,
        text: str,
        source: str = "<text>",
        n_nodes: int | None = None,
        duration_s: float | None = None,
    ) -> TraceMobility:
        """Parse setdest ``text``; ``source`` names it in error messages."""
        events = _parse(text, source)
        found = 1 + max((e[1] for e in events), default=-1)
        require(found >= 1, source, "(no node lines)", "at least one $node_(i) line")
        if n_nodes is not None:
            require(
                n_nodes == found,
                "nodes",
                n_nodes,
                f"the {found} nodes that {source} describes",
            )
        table = _build_segments(events, found)
        if duration_s is None:
            finite = table.start_s[np.isfinite(table.start_s)]
            duration_s = float(finite.max()) if finite.size else 0.0
        obj = cls(table, duration_s)
        obj.source = source
        return obj


def read_setdest(
    path: str | Path, n_nodes: int | None = None, duration_s: float | None = None
) -> TraceMobility:
    """Read an ns-2 setdest trace file into a :class:`TraceMobility`."""
    return TraceMobility.from_file(path, n_nodes=n_nodes, duration_s=duration_s)


# An event: (time, node, kind, values, order) with kind "X"/"Y"/"Z" (a coordinate jump)
# or "dest" (values = (x, y, speed)). order = (0, line) for the initial `$node_(i) set` lines,
# which Tcl runs while reading the script, and (1, line) for `$ns_ at` events, so at equal
# times initial positions come first and events keep their file order.
_Event = tuple[float, int, str, tuple[float, ...], tuple[int, int]]


def _parse(text: str, source: str) -> list[_Event]:
    events: list[_Event] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#") or _GOD_RE.match(line):
            continue

        def bad(why: str, line: str = line, lineno: int = lineno) -> InputError:
            return InputError(f"{source}:{lineno}", line, why)

        m = _SET_RE.match(line)
        if m:
            value = _coordinate(m[3], bad)
            events.append((0.0, _node(m[1], bad), m[2], (value,), (0, lineno)))
            continue
        m = _AT_RE.match(line)
        if not m:
            raise bad('$node_(i) set X_|Y_|Z_ v, or $ns_ at t "$node_(i) setdest x y speed"')
        t = _number(m[1], bad)
        if not 0 <= t <= MAX_TIME_S:
            raise bad(f"event times from 0 to {MAX_TIME_S:g} s")
        inner = m[2].strip()
        if _GOD_RE.match(inner):
            continue
        d = _SETDEST_RE.match(inner)
        if d:
            x, y = _coordinate(d[2], bad), _coordinate(d[3], bad)
            speed = _number(d[4], bad)
            if speed != 0 and not MIN_SPEED_MPS <= speed <= MAX_SPEED_MPS:
                raise bad(f"a speed of 0 or {MIN_SPEED_MPS:g} to {MAX_SPEED_MPS:g} m/s")
            events.append((t, _node(d[1], bad), "dest", (x, y, speed), (1, lineno)))
            continue
        s = _SET_RE.match(inner)
        if s:
            value = _coordinate(s[3], bad)
            events.append((t, _node(s[1], bad), s[2], (value,), (1, lineno)))
            continue
        raise bad('an event "$node_(i) setdest x y speed" or "$node_(i) set X_|Y_|Z_ v"')
    return events


def _node(token: str, bad: Callable[[str], InputError]) -> int:
    node = int(token)
    if node >= MAX_NODES:
        raise bad(f"node indices below {MAX_NODES}")
    return node


def _coordinate(token: str, bad: Callable[[str], InputError]) -> float:
    value = _number(token, bad)
    if abs(value) > MAX_COORDINATE_M:
        raise bad(f"coordinates within +-{MAX_COORDINATE_M:g} m")
    return value


def _number(token: str, bad: Callable[[str], InputError]) -> float:
    try:
        value = float(token)
    except ValueError:
        raise bad(f"a number (not {token!r})") from None
    if not np.isfinite(value):
        raise bad(f"a finite number (not {token!r})")
    return value


def _build_segments(events: list[_Event], n_nodes: int) -> SegmentTable:
    """Turn the events into exact piecewise-linear segments, following ns-2 semantics."""
    per_node: dict[int, list[_Event]] = defaultdict(list)
    for ev in events:
        per_node[ev[1]].append(ev)
    node_ids: list[int] = []
    starts: list[float] = []
    points: list[tuple[float, float]] = []
    vels: list[tuple[float, float]] = []
    for node in range(n_nodes):
        evs = sorted(per_node.get(node, []), key=lambda e: (e[0], e[4]))
        # Segments of this node as [start, x, y, vx, vy]; the first one starts at 0.
        segs: list[list[float]] = [[0.0, 0.0, 0.0, 0.0, 0.0]]
        for t, _, kind, vals, _ in evs:
            if kind == "Z":  # motion is 2-D: Z neither moves nor stops the node
                continue
            # Where the node is at t, given the segments so far (the last one starting <= t).
            # Events come in time order and only the pending arrival can start after t.
            j = len(segs) - 1
            while segs[j][0] > t:
                j -= 1
            s0, x0, y0, vx, vy = segs[j]
            x, y = x0 + vx * (t - s0), y0 + vy * (t - s0)
            del segs[j + 1 :]  # a new command replaces any pending arrival
            if kind in ("X", "Y"):
                x, y = (vals[0], y) if kind == "X" else (x, vals[0])
                segs.append([t, x, y, 0.0, 0.0])
                continue
            dx, dy, speed = vals[0] - x, vals[1] - y, vals[2]
            dist = float(np.hypot(dx, dy))
            if speed == 0.0 or dist == 0.0:
                segs.append([t, x, y, 0.0, 0.0])
                continue
            travel = dist / speed
            segs.append([t, x, y, dx / travel, dy / travel])
            segs.append([t + travel, vals[0], vals[1], 0.0, 0.0])
        for s in segs:
            node_ids.append(node)
            starts.append(s[0])
            points.append((s[1], s[2]))
            vels.append((s[3], s[4]))
    return SegmentTable(
        node=np.asarray(node_ids, dtype=np.int64),
        start_s=np.asarray(starts, dtype=float),
        start_m=np.asarray(points, dtype=float).reshape(-1, 2),
        velocity_mps=np.asarray(vels, dtype=float).reshape(-1, 2),
        n_nodes=n_nodes,
    )
