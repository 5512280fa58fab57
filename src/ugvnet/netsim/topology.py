"""Where every node is, and who can hear whom, cheaply at any simulated time.

:class:`PositionTable` turns a :class:`~ugvnet.mobility.base.NodeMobility` into one flat
table of per-node linear segments (:func:`ugvnet.mobility.ns2_trace.mobility_segments`):
exact for Random Waypoint legs, traces, static and pinned nodes and for
:class:`~ugvnet.mobility.base.SampledMobility` models such as Gauss-Markov (linear between
samples); any other model is sampled every ``sample_step_s``. Memory is O(segments), i.e.
O(nodes x time). Segment ``i`` is kept in complex form ``z(t) = offset_i + velocity_i t``
(x real, y imaginary); a node's segment at ``t`` is found by one ``searchsorted`` on the
integer keys ``node * stride + rank(start)`` for any set of nodes at once, ``rank`` being
the index of a time among all distinct segment starts. The keys are exact: a float key
``node * span + start`` would merge a node's segments that start less than one unit in the
last place of ``node * span`` apart (2.2e-16 s at node 1; 1e-4 s at node 1000 over 1e9 s)
and use the later one too early.

Neighbour candidates come from square cells rebuilt every ``epoch_s`` (1 s) from the
positions at the epoch's start. The cell side is the largest reception distance plus
``2 vmax epoch_s``, so every node that can be within reach of a sender at any time of the
epoch lies in the sender's cell or the eight around it; exact distances are then computed
for those candidates only. A query costs O(local density), not O(N), so a run costs about
O(nodes x time) instead of O(N^2 x time). ``search="all"`` (every node is a candidate, one
vectorised distance computation per frame) gives identical results and is cheaper for small
networks; the default ``"auto"`` switches to the grid from :data:`GRID_MIN_NODES` nodes.
"""

from __future__ import annotations

import bisect
import math
from typing import Literal

import numpy as np

from ugvnet.mobility.base import NodeMobility
from ugvnet.mobility.ns2_trace import mobility_segments

NeighbourSearch = Literal["auto", "grid", "all"]

#: With ``search="auto"`` the cell grid is used from this many nodes on; below it one
#: vectorised all-pairs distance per frame is cheaper (``bench_netsim.py --scaling``).
GRID_MIN_NODES = 300


class PositionTable:
    """Positions of all nodes at any time in ``[0, duration_s]`` plus neighbour candidates.

    Parameters
    ----------
    mobility:
        The motion of all nodes.
    duration_s:
        Simulated horizon in seconds; times beyond it (or beyond the model's own duration)
        are clamped, as the mobility models do.
    sample_step_s:
        Sampling step for models that are not piecewise linear.
    max_reach_m:
        Largest distance at which a frame can be received (the channel's candidate radius).
    search:
        ``"grid"`` (cells), ``"all"`` (every node is a candidate) or ``"auto"`` (default:
        the grid from :data:`GRID_MIN_NODES` nodes on).
    epoch_s:
        How long one set of candidate cells is used, in seconds.
    """

    def __init__(
        self,
        mobility: NodeMobility,
        duration_s: float,
        sample_step_s: float,
        max_reach_m: float,
        search: NeighbourSearch = "auto",
        epoch_s: float = 1.0,
    ) -> None:
        n = self.n_nodes = int(mobility.n_nodes)
        self.duration_s = float(duration_s)
        self._t_max = min(self.duration_s, float(mobility.duration_s))
        seg = mobility_segments(mobility, self.duration_s, sample_step_s)
        node = np.asarray(seg.node, dtype=np.int64)
        t0 = np.asarray(seg.start_s, dtype=float)
        first = np.r_[True, node[1:] != node[:-1]]
        relevant = first | (t0 <= self.duration_s)  # later segments are never reached
        node, t0 = node[relevant], t0[relevant]
        p0 = np.asarray(seg.start_m, dtype=float)[relevant]
        v = np.asarray(seg.velocity_mps, dtype=float)[relevant]
        self.n_segments = int(node.size)
        self._starts = np.unique(t0)  # distinct segment start times, ascending
        self._starts_list = self._starts.tolist()
        self._stride = int(self._starts.size) + 1
        self._keys = node * self._stride + np.searchsorted(self._starts, t0)
        self._keys_list = self._keys.tolist()
        self._node_offsets = np.arange(n, dtype=np.int64) * self._stride
        self._rank_t, self._rank_value = math.nan, -1
        self._zvel = v[:, 0] + 1j * v[:, 1]
        self._offset = (p0[:, 0] + 1j * p0[:, 1]) - self._zvel * t0
        self._offset_list = self._offset.tolist()
        self._zvel_list = self._zvel.tolist()
        self.max_speed_mps = float(np.abs(self._zvel).max(initial=0.0))
        # candidate cells are rebuilt every epoch; nobody moves more than vmax * epoch in one
        self.epoch_s = float(epoch_s) if self.max_speed_mps > 0 else max(self.duration_s, 1.0)
        self.epoch_margin_m = self.max_speed_mps * self.epoch_s
        self.cell_m = float(max_reach_m + 2.0 * self.epoch_margin_m) * (1 + 1e-9)
        if search == "auto":
            search = "grid" if n >= GRID_MIN_NODES else "all"
        self.search = search
        self._all = np.arange(n)
        # every node's segment, kept while no segment starts (``_all_segments``)
        self._seg_rank = -2  # no rank: -1 is a time before every start
        self._seg_offset = self._offset[:0]
        self._seg_zvel = self._zvel[:0]
        self._cells: dict[int, list[tuple[np.ndarray, int, np.ndarray]]] = {}
        self._cache_t = math.nan
        self._cache_pos = np.zeros((n, 2))
        # ``nodes_in_reach``: every node's segment as Python numbers (per rank), and per node
        # the nodes that can come within a reach during the current epoch (per epoch, reach)
        self._continuous = self._is_continuous(node, t0)
        self._list_rank = -2
        self._list_offset: list[complex] = []
        self._list_zvel: list[complex] = []
        self._near_key: tuple[int, float] = (-1, math.nan)
        self._near: list[list[int]] = []

    def _is_continuous(self, node: np.ndarray, t0: np.ndarray) -> bool:
        """Whether every node's motion is continuous: each segment starts where the
        node's previous one has got to (a trace's ``set X_`` jumps; legs do not), to 1 mm."""
        same = node[1:] == node[:-1]
        if not same.any():
            return True
        reached = self._offset[:-1][same] + self._zvel[:-1][same] * t0[1:][same]
        started = self._offset[1:][same] + self._zvel[1:][same] * t0[1:][same]
        return bool(np.abs(reached - started).max() <= 1e-3)

    # ----------------------------------------------------------------- positions
    def _clamp(self, t_s: float) -> float:
        return t_s if 0.0 <= t_s <= self._t_max else min(max(t_s, 0.0), self._t_max)

    def _rank(self, t: float) -> int:
        """Index of the latest distinct segment start at or before ``t`` (s); the last
        answer is kept, as a frame asks for the same time several times."""
        if t != self._rank_t:
            self._rank_t, self._rank_value = t, bisect.bisect_right(self._starts_list, t) - 1
        return self._rank_value

    def _segments_of(self, query_offsets: np.ndarray, t: float) -> np.ndarray:
        """Segment index of each node (given as ``node * stride``) at clamped time ``t``."""
        # the method, not np.searchsorted: same result without the Python-level wrapper
        return self._keys.searchsorted(query_offsets + self._rank(t), side="right") - 1

    def _all_segments(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position offsets and complex velocities of every node's segment at clamped time
        ``t``, shape ``(N,)`` each: those of :meth:`_segments_of` at ``t``, reused while no
        segment starts (the rank of ``t`` is unchanged), which covers most frames of a run.
        The segment of every node depends on ``t`` only through that rank, so this is exact."""
        rank = self._rank(t)
        if rank != self._seg_rank:
            idx = self._keys.searchsorted(self._node_offsets + rank, side="right") - 1
            self._seg_rank = rank
            self._seg_offset = self._offset[idx]
            self._seg_zvel = self._zvel[idx]
        return self._seg_offset, self._seg_zvel

    def positions(self, t_s: float) -> np.ndarray:
        """Positions of all nodes at ``t_s`` in metres, shape ``(N, 2)`` (cached per time;
        do not modify the returned array)."""
        if t_s == self._cache_t:
            return self._cache_pos
        t = self._clamp(t_s)
        idx = self._segments_of(self._node_offsets, t)
        z = self._offset[idx] + self._zvel[idx] * t
        pos = np.column_stack((z.real, z.imag))
        self._cache_t = t_s
        self._cache_pos = pos
        return pos

    def velocities(self, t_s: float) -> np.ndarray:
        """Velocities of all nodes at ``t_s`` in m/s, shape ``(N, 2)`` (zero outside the
        motion's time span, as the mobility models give)."""
        if t_s < 0.0 or t_s > self._t_max:
            return np.zeros((self.n_nodes, 2))
        zv = self._zvel[self._segments_of(self._node_offsets, t_s)]
        return np.column_stack((zv.real, zv.imag))

    def _z(self, node: int, t: float) -> complex:
        i = bisect.bisect_right(self._keys_list, node * self._stride + self._rank(t)) - 1
        return self._offset_list[i] + self._zvel_list[i] * t

    def distance(self, a: int, b: int, t_s: float) -> float:
        """Distance in metres between nodes ``a`` and ``b`` at ``t_s``."""
        t = self._clamp(t_s)
        return abs(self._z(a, t) - self._z(b, t))

    # ----------------------------------------------------------------- neighbours
    def candidates(self, sender: int, t_s: float) -> np.ndarray:
        """Nodes (sender included) that may be within reach of ``sender`` at ``t_s``."""
        if self.search == "all":
            return self._all
        return self._block(sender, self._clamp(t_s))[0]

    def _block(self, sender: int, t: float) -> tuple[np.ndarray, int, np.ndarray]:
        epoch = int(t / self.epoch_s)
        blocks = self._cells.get(epoch)
        if blocks is None:
            blocks = self._build_cells(epoch)
        return blocks[sender]

    def _build_cells(self, epoch: int) -> list[tuple[np.ndarray, int, np.ndarray]]:
        """Per node: (candidate nodes, the node's own index among them, their query
        offsets), from cells of side ``cell_m`` at the epoch's start: every node within
        reach of a sender at any time of the epoch is in the sender's 3 x 3 cells."""
        pos = self.positions(min(epoch * self.epoch_s, self.duration_s))
        cells = np.floor(pos / self.cell_m).astype(np.int64).tolist()
        by_cell: dict[tuple[int, int], list[int]] = {}
        for node, (cx, cy) in enumerate(cells):
            by_cell.setdefault((cx, cy), []).append(node)
        per_node: list = [None] * self.n_nodes
        for (cx, cy), members in by_cell.items():
            near: list[int] = []
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    near.extend(by_cell.get((cx + dx, cy + dy), ()))
            near.sort()
            block = np.array(near, dtype=np.intp)
            offsets = block * self._stride
            for node in members:
                per_node[node] = (block, bisect.bisect_left(near, node), offsets)
        if len(self._cells) >= 8:  # queries move forward in time: keep the recent epochs
            self._cells.pop(next(iter(self._cells)))
        self._cells[epoch] = per_node
        return per_node

    def in_reach(self, sender: int, t_s: float, reach_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Nodes other than ``sender`` within ``reach_m`` of it at ``t_s`` and their
        distances in metres; both arrays in increasing node order, new on every call (the
        caller may modify them)."""
        t = self._clamp(t_s)
        zs = self._z(sender, t)
        if self.search == "all":
            offset, zvel = self._all_segments(t)
            dist = np.abs(offset + zvel * t - zs)
            dist[sender] = np.inf
            keep = (dist <= reach_m).nonzero()[0]  # np.flatnonzero without its wrapper
            return keep, dist[keep]
        nodes, me, offsets = self._block(sender, t)
        idx = self._segments_of(offsets, t)
        dist = np.abs(self._offset[idx] + self._zvel[idx] * t - zs)
        dist[me] = np.inf
        keep = dist <= reach_m
        return nodes[keep], dist[keep]

    def nodes_in_reach(self, sender: int, t_s: float, reach_m: float) -> list[int]:
        """The nodes of :meth:`in_reach` (the same ones, decided by the same arithmetic), as
        a list and without distances; cheaper for the few nodes a unit disk reaches.

        With all-pairs search and continuous motion, the distances are computed in plain
        Python for only the nodes that were within ``reach_m + 2 vmax epoch_s`` of the
        sender at the epoch's start (nobody else can be within reach during the epoch);
        the positions and distances use the complex operations of :meth:`in_reach` in the
        same order. A distance within 1e-12 relative of ``reach_m`` (where the two
        implementations of the complex modulus could round apart) falls back to
        :meth:`in_reach` for the frame, so the answer is always its answer."""
        if self.search != "all" or not self._continuous:
            return self.in_reach(sender, t_s, reach_m)[0].tolist()
        t = self._clamp(t_s)
        rank = self._rank(t)
        if rank != self._list_rank:
            offset, zvel = self._all_segments(t)
            self._list_rank = rank
            self._list_offset = offset.tolist()
            self._list_zvel = zvel.tolist()
        epoch = int(t / self.epoch_s)
        if (epoch, reach_m) != self._near_key:
            self._build_near(epoch, reach_m)
        off, vel = self._list_offset, self._list_zvel
        zs = off[sender] + vel[sender] * t
        inside, outside = reach_m * (1.0 - 1e-12), reach_m * (1.0 + 1e-12)
        out: list[int] = []
        for c in self._near[sender]:
            d = abs(off[c] + vel[c] * t - zs)
            if d <= inside:
                out.append(c)
            elif d <= outside:
                return self.in_reach(sender, t_s, reach_m)[0].tolist()
        return out

    def _build_near(self, epoch: int, reach_m: float) -> None:
        """Per node, the other nodes within ``reach_m + 2 vmax epoch_s`` (plus slack for
        rounding) at the start of ``epoch``, in increasing order."""
        pos = self.positions(min(epoch * self.epoch_s, self.duration_s))
        bound = (reach_m + 2.0 * self.epoch_margin_m) * (1.0 + 1e-9) + 1e-6
        x, y = pos[:, 0], pos[:, 1]
        d2 = np.subtract.outer(x, x)
        d2 *= d2
        dy = np.subtract.outer(y, y)
        dy *= dy
        d2 += dy
        near = d2 <= bound * bound
        np.fill_diagonal(near, False)
        # row by row from one flat index array: each row's slice of the column numbers
        flat = near.ravel().nonzero()[0]
        n = self.n_nodes
        ends = flat.searchsorted(np.arange(1, n + 1) * n).tolist()
        cols = (flat % n).tolist()
        self._near = [cols[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]
        self._near_key = (epoch, reach_m)

    def distances_from(self, sender: int, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """All candidate nodes other than ``sender`` and their distances (m) at ``t_s``."""
        return self.in_reach(sender, t_s, np.finfo(float).max)
