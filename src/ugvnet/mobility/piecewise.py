"""Exact piecewise-linear motion for many nodes, with a vectorised position lookup.

Random Waypoint legs, replayed ns-2 ``setdest`` traces and static nodes are all
piecewise-linear in time: node n is at ``p0 + v (t - t0)`` on its segment ``[t0, t1)``.
:class:`PiecewiseLinearMobility` stores every node's segments in one flat table sorted by
(node, start time) and answers ``positions(t)`` for all nodes with a single
``np.searchsorted`` (O(N log S)), which is what the network simulator calls most.

The lookup is exact for any start times: times are replaced by their rank among the
distinct start times, so the combined (node, time) key is an integer and two segments
never collide however close their times are or however large (a key of floats such as
``node * span + t`` rounds ``2e-16`` s away next to ``span = 1e300``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ugvnet.mobility.base import NodeMobility


@dataclass(frozen=True)
class SegmentTable:
    """Piecewise-linear motion of ``n_nodes`` nodes as flat arrays, sorted by (node, start).

    Attributes
    ----------
    node: node index of each segment, shape ``(S,)``, non-decreasing.
    start_s: segment start times (s), shape ``(S,)``, non-decreasing within a node; every
        node's first segment starts at 0.
    start_m: position at the segment start (m), shape ``(S, 2)``.
    velocity_mps: constant velocity on the segment (m/s), shape ``(S, 2)``; a segment lasts
        until the node's next segment starts (the last one forever).
    n_nodes: number of nodes.
    """

    node: np.ndarray
    start_s: np.ndarray
    start_m: np.ndarray
    velocity_mps: np.ndarray
    n_nodes: int

    def end_s(self) -> np.ndarray:
        """End time of each segment (the next segment's start; inf for a node's last)."""
        end = np.full(self.start_s.shape, np.inf)
        same = self.node[1:] == self.node[:-1]
        end[:-1][same] = self.start_s[1:][same]
        return end


class PiecewiseLinearMobility(NodeMobility):
    """Nodes moving with constant velocity between breakpoints (exact, not sampled).

    Positions and velocities are defined on ``[0, duration_s]``; a query outside is clamped
    to the interval for positions, and gives zero velocity, as :class:`SampledMobility` does.
    At a breakpoint the velocity is that of the segment starting there (right-continuous).
    """

    def __init__(self, segments: SegmentTable, duration_s: float) -> None:
        node = np.asarray(segments.node, dtype=np.int64)
        t0 = np.asarray(segments.start_s, dtype=float)
        p0 = np.asarray(segments.start_m, dtype=float).reshape(-1, 2)
        v = np.asarray(segments.velocity_mps, dtype=float).reshape(-1, 2)
        n_nodes = int(segments.n_nodes)
        if not (node.shape == t0.shape == p0.shape[:1] == v.shape[:1]):
            raise ValueError("segment arrays must have matching lengths")
        if n_nodes < 1 or node.size == 0:
            raise ValueError("need at least one node and one segment")
        if np.any(np.diff(node) < 0) or node[0] != 0 or node[-1] != n_nodes - 1:
            raise ValueError("segments must be sorted by node, covering nodes 0..n_nodes-1")
        first = np.flatnonzero(np.r_[True, node[1:] != node[:-1]])
        if first.size != n_nodes or np.any(t0[first] != 0.0):
            raise ValueError("every node needs a first segment starting at t = 0")
        same = node[1:] == node[:-1]
        if np.any(np.diff(t0)[same] < 0):
            raise ValueError("segment start times must be non-decreasing within a node")
        self.n_nodes = n_nodes
        self.duration_s = float(duration_s)
        self._table = SegmentTable(node, t0, p0, v, n_nodes)
        self._t0, self._p0, self._v = t0, p0, v
        # One sorted integer key array for all nodes: node n's segment starting at the r-th
        # distinct start time has key n * U + r (U distinct times), so one searchsorted on
        # the keys finds every node's segment, exactly.
        self._times = np.unique(t0)
        distinct = self._times.size
        self._keys = node * distinct + np.searchsorted(self._times, t0)
        self._query_offsets = np.arange(n_nodes, dtype=np.int64) * distinct

    @property
    def segments(self) -> SegmentTable:
        """The exact motion as a :class:`SegmentTable` (read-only arrays)."""
        return self._table

    def _rank(self, tq: np.ndarray | float) -> np.ndarray:
        """Index of the last distinct start time <= ``tq`` (>= 0: the first time is 0)."""
        return np.searchsorted(self._times, tq, side="right") - 1

    def _lookup(self, t_s: float) -> tuple[np.ndarray, float]:
        tq = min(max(float(t_s), 0.0), self.duration_s)
        idx = np.searchsorted(self._keys, self._query_offsets + self._rank(tq), side="right") - 1
        return idx, tq

    def positions(self, t_s: float) -> np.ndarray:
        idx, tq = self._lookup(t_s)
        return self._p0[idx] + self._v[idx] * (tq - self._t0[idx])[:, None]

    def positions_many(self, times_s: np.ndarray) -> np.ndarray:
        """Positions at many times in one lookup, shape ``(len(times_s), n_nodes, 2)``."""
        tq = np.clip(np.asarray(times_s, dtype=float).ravel(), 0.0, self.duration_s)
        query = self._query_offsets + self._rank(tq)[:, None]
        idx = np.searchsorted(self._keys, query, side="right") - 1
        return self._p0[idx] + self._v[idx] * (tq[:, None] - self._t0[idx])[..., None]

    def velocities(self, t_s: float) -> np.ndarray:
        if t_s < 0.0 or t_s > self.duration_s:
            return np.zeros((self.n_nodes, 2))
        idx, _ = self._lookup(t_s)
        return self._v[idx]
