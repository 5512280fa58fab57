r"""The reachability bound: which packets *some* protocol could have delivered.

A packet generated at :math:`t_c` by source :math:`s` for destination :math:`d` counts as
reachable when a **journey** exists in the time-varying graph of the run: a sequence of
links :math:`(s, v_1), (v_1, v_2), \dots, (v_k, d)` used at non-decreasing times
:math:`t_1 \le t_2 \le \dots`, each link in reach at its time, within the packet's
lifetime:

- the source may hold the packet up to ``source_buffer_s`` before its first hop
  (:math:`t_1 \le t_c + B`; AODV's ``buffer_timeout_s`` by default);
- every relay may hold it up to ``hop_hold_s`` between receiving and forwarding
  (:math:`t_{i+1} - t_i \le h`);
- it arrives within ``transit_s`` of its first hop, and by the end of the run.

Without the transit limit two relays could "hold" a packet for ever by passing it back and
forth, and the bound would say nearly every packet is reachable.

No protocol can deliver a packet without such a journey, so the fraction of reachable
packets is an upper bound of the PDR of every protocol whose source and relays hold
packets no longer than that (a data packet crosses a link only when the receiver is in
reach, :mod:`ugvnet.netsim.link`). ``reachable_instant_frac`` is the older, stricter
notion: the destination is connected to the source at the generation instant. Buffering
protocols beat that one, so it is reported beside the bound, not as a bound.

**Computation** (earliest-arrival flooding over a contact sequence). Time is cut into
windows of ``window_s`` (:math:`w`). Two nodes are in *contact* during window :math:`k`
when, at the window's start or at its end, they are at most the reach plus
:math:`2 v_{max} w` apart. A node moving continuously stays within :math:`v_{max} w` of
both; a node that jumps once inside the window (a trace's ``set X_``) stays within it of
the sample on its side of the jump. So every link in reach at some instant of the window
is a contact: the contact graph over-approximates the links and the bound stays an upper
bound (for motion with at most one jump per node and window). Within a window a packet
crosses a whole connected component of contacts (zero transmission time is allowed); a
node reached in window :math:`k` may hold it through window
:math:`k + \lfloor h / w \rfloor + 1`.
What follows a departure from source :math:`s` in window :math:`k_d` does not depend on
the packet, so one flood per (source, departure window) serves all packets of the source;
floods of all departure windows advance together, one vectorised step per window. Cost:
:math:`O(K N \log N)` for the contact labels plus :math:`O(S K T N)` for :math:`S`
sources, :math:`K` windows and :math:`T` windows of transit.

**Sharing between runs.** The contact labels and the components at the packets' generation
instants depend only on the sampled positions (and the radius), not on the protocol or the
packets' endpoints. :data:`LABEL_MEMO` keeps them per process, keyed by a digest of the
samples, so the runs of a campaign that share a trace (every protocol and every (s, d) pair
of a network size and distribution) compute them once per worker; a hit is bit-identical
to a fresh computation by construction.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from pydantic import Field

from ugvnet.config_io import StrictModel
from ugvnet.netsim.metrics import DENSE_REACHABILITY_MAX_NODES


class ReachabilityConfig(StrictModel):
    """Packet lifetime assumed by the reachability bound (docs/reachability.md).

    ``source_buffer_s``: longest wait at the source before the first hop; None takes the
    protocol's ``buffer_timeout_s`` (AODV and LocPred: 30 s). ``hop_hold_s``: longest
    time a relay holds a packet. ``transit_s``: longest time from the first hop to the
    arrival. ``window_s``: length of one contact window (s).
    """

    source_buffer_s: float | None = Field(None, ge=0, le=1e5)
    hop_hold_s: float = Field(1.0, ge=0, le=1e5)
    transit_s: float = Field(10.0, ge=0, le=1e5)
    window_s: float = Field(0.5, ge=1e-3, le=60.0)


#: Source hold time when neither the configuration nor the protocol gives one (s): the
#: buffer timeout of AODV (RFC 3561 leaves it open; ns-3 uses 30 s).
DEFAULT_SOURCE_BUFFER_S = 30.0


def source_buffer_s(config: ReachabilityConfig, routers: Sequence[object]) -> float:
    """The source hold time: ``config.source_buffer_s``, else the routers' own
    ``params.buffer_timeout_s`` (the longest), else :data:`DEFAULT_SOURCE_BUFFER_S`."""
    if config.source_buffer_s is not None:
        return config.source_buffer_s
    timeouts = [
        float(t)
        for r in routers
        if (t := getattr(getattr(r, "params", None), "buffer_timeout_s", None)) is not None
    ]
    return max(timeouts, default=DEFAULT_SOURCE_BUFFER_S)


@dataclass(frozen=True)
class ReachabilityResult:
    """Per generated packet (generation order): ``journey`` (the bound) and ``instant``
    (connected at the generation instant), both boolean arrays of shape ``(P,)``."""

    journey: np.ndarray
    instant: np.ndarray


class LabelMemo:
    """Component labels of recent position samples, keyed by a digest of their inputs.

    The labels are a pure function of the sampled positions, the link radius and the kind
    of graph, and the key is a BLAKE2b digest of exactly those, so a hit returns what a
    fresh computation would (bit for bit). Campaign runs of one network size and spatial
    distribution move on one trace and generate their packets at the same instants, so
    each worker process computes a trace's labels once and its other runs (every
    protocol, every (s, d) pair) reuse them. Entries are evicted oldest first once they
    hold more than ``max_bytes``; an entry larger than that is not kept. Returned arrays
    are read-only.
    """

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self.hits = 0
        self.misses = 0
        self._entries: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    @staticmethod
    def key(kind: str, samples: np.ndarray, *params: float) -> bytes:
        """The digest of ``kind``, the float ``params`` and the samples' shape and bytes."""
        digest = hashlib.blake2b(digest_size=20)
        digest.update(repr((kind, samples.shape, str(samples.dtype), *params)).encode())
        digest.update(np.ascontiguousarray(samples).tobytes())
        return digest.digest()

    def get_or_compute(self, key: bytes, compute: Callable[[], np.ndarray]) -> np.ndarray:
        """The stored labels of ``key``, else ``compute()`` (stored when it fits)."""
        with self._lock:
            found = self._entries.get(key)
            if found is not None:
                self._entries.move_to_end(key)
                self.hits += 1
                return found
            self.misses += 1
        value = compute()
        value.flags.writeable = False
        if value.nbytes <= self.max_bytes:
            with self._lock:
                if key not in self._entries:
                    self._entries[key] = value
                    self._bytes += value.nbytes
                while self._bytes > self.max_bytes:
                    _, old = self._entries.popitem(last=False)
                    self._bytes -= old.nbytes
        return value

    def clear(self) -> None:
        """Forget every entry and reset the counters."""
        with self._lock:
            self._entries.clear()
            self._bytes = 0
            self.hits = self.misses = 0


#: The process's memo of contact and instant labels (a few traces of a campaign at a time).
LABEL_MEMO = LabelMemo(max_bytes=64 * 2**20)


def _pairs_per_sample(
    samples: np.ndarray, radius_m: float
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(sample, a, b) index arrays of the node pairs at most ``radius_m`` apart in each
    sample of ``samples`` (S, N, 2), each unordered pair once: up to
    :data:`DENSE_REACHABILITY_MAX_NODES` nodes from dense complex distances, beyond from a
    k-d tree; the same distance tests as :func:`~ugvnet.netsim.metrics.reachability`, so
    the same graphs."""
    count, n = samples.shape[0], samples.shape[1]
    if n <= DENSE_REACHABILITY_MAX_NODES:
        # (samples, N, N) blocks of about 2e5 pairs stay in cache: 4e6 took 4x longer
        chunk = max(1, 200_000 // (n * n))
        upper = np.triu(np.ones((n, n), dtype=bool), 1)  # each unordered pair once
        for lo in range(0, count, chunk):
            z = samples[lo : lo + chunk, :, 0] + 1j * samples[lo : lo + chunk, :, 1]
            k, a, b = np.nonzero((np.abs(z[:, :, None] - z[:, None, :]) <= radius_m) & upper)
            yield lo + k, a, b
    else:
        from scipy.spatial import cKDTree  # here: every configuration load imports this module

        for sample, pos in enumerate(samples):
            pairs = cKDTree(pos).query_pairs(radius_m, output_type="ndarray")
            yield np.full(len(pairs), sample), pairs[:, 0], pairs[:, 1]


def _block_labels(rows: list[np.ndarray], cols: list[np.ndarray], blocks: int, n: int):
    """Per-block connected-component labels, shape ``(blocks, n)``, each block's from 0, of
    one graph whose node ``k * n + v`` is node ``v`` of block ``k`` (edges stay in a block,
    so its components are the blocks' components; one sparse call for all of them)."""
    from scipy.sparse import coo_matrix  # here: keeps SciPy out of every CLI start
    from scipy.sparse.csgraph import connected_components

    r = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    c = np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(r.size, dtype=np.int8), (r, c)), shape=(blocks * n,) * 2)
    labels = connected_components(graph, directed=False)[1].reshape(blocks, n)
    # per block, labels from 0 (the flood sizes its tables by the largest label)
    return labels - labels.min(axis=1, keepdims=True)


#: Most node pairs held at once while the component labels of many blocks are computed
#: (:func:`_streamed_block_labels`). A 1000-node run collects about 1e5 pairs a window, and
#: SciPy copies the graph twice more: holding every window's pairs took 290 MB of a 20 s
#: run and grew with the duration; blocks are labelled in groups of at most about this many
#: pairs instead.
MAX_PENDING_PAIRS = 250_000


def _streamed_block_labels(
    edges: Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]], blocks: int, n: int
) -> np.ndarray:
    """Per-block component labels ``(blocks, n)`` (as :func:`_block_labels`) of the edges
    that ``edges`` yields as ``(block, a, b)`` index arrays, with memory bounded by
    :data:`MAX_PENDING_PAIRS` instead of growing with the number of blocks.

    Contract of ``edges``: once a yield holds block ``B``, no later yield holds a block
    below ``B``, so every block below the highest one seen so far is complete. Each block's
    labels depend on its own edges only (numbered by the smallest node of each component,
    from 0), so labelling the blocks in groups gives the same labels as all at once."""
    parts: list[np.ndarray] = []
    pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    held = 0
    start = 0  # the first block not labelled yet

    def flush(stop: int) -> None:
        nonlocal pending, held, start
        block = np.concatenate([w for w, _, _ in pending]) if pending else np.zeros(0, np.int64)
        a = np.concatenate([x for _, x, _ in pending]) if pending else block
        b = np.concatenate([y for _, _, y in pending]) if pending else block
        now = block < stop
        offset = (block[now] - start) * n
        parts.append(_block_labels([offset + a[now]], [offset + b[now]], stop - start, n))
        later = ~now
        pending = [(block[later], a[later], b[later])] if later.any() else []
        held = int(later.sum())
        start = stop

    for block, a, b in edges:
        if block.size == 0:
            continue
        pending.append((block, a, b))
        held += block.size
        if held >= MAX_PENDING_PAIRS and int(block.max()) > start:
            flush(int(block.max()))
    flush(blocks)
    return np.concatenate(parts)


def contact_labels(
    positions_at: Callable[[float], np.ndarray],
    duration_s: float,
    reach_m: float,
    max_speed_mps: float,
    window_s: float,
) -> np.ndarray:
    """Connected-component label of every node in each contact window, shape ``(K, N)``
    with ``K = ceil(duration_s / window_s)`` (read-only; memoised in :data:`LABEL_MEMO`)."""
    windows = max(1, int(np.ceil(duration_s / window_s - 1e-9)))
    radius = reach_m + 2.0 * max_speed_mps * window_s
    ends = np.minimum(np.arange(windows + 1) * window_s, duration_s)
    samples = np.stack([positions_at(float(t)) for t in ends])  # (K + 1, N, 2)
    n = samples.shape[1]

    def window_pairs() -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        for k, a, b in _pairs_per_sample(samples, radius):
            window = np.concatenate([k - 1, k])  # sample k ends window k - 1, starts window k
            ok = (window >= 0) & (window < windows)
            yield window[ok], np.concatenate([a, a])[ok], np.concatenate([b, b])[ok]

    def compute() -> np.ndarray:
        return _streamed_block_labels(window_pairs(), windows, n)

    key = LABEL_MEMO.key("contact", samples, radius, float(windows))
    return LABEL_MEMO.get_or_compute(key, compute)


def reachable_at_instants(
    positions_at: Callable[[float], np.ndarray],
    times_s: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    range_m: float,
) -> np.ndarray:
    """Whether ``dst[i]`` is connected to ``src[i]`` over links of length <= ``range_m`` at
    ``times_s[i]``, shape ``(P,)``: the answer of
    :func:`~ugvnet.netsim.metrics.reachability` (the same distance tests), from the
    components of the graph at every distinct instant (memoised in :data:`LABEL_MEMO`)."""
    times = np.asarray(times_s, dtype=float)
    if times.size == 0:
        return np.zeros(0, dtype=bool)
    instants, which = np.unique(times, return_inverse=True)
    samples = np.stack([positions_at(float(t)) for t in instants])  # (T, N, 2)
    n = samples.shape[1]

    def compute() -> np.ndarray:
        return _streamed_block_labels(_pairs_per_sample(samples, range_m), instants.size, n)

    labels = LABEL_MEMO.get_or_compute(LABEL_MEMO.key("instant", samples, range_m), compute)
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    return labels[which, src] == labels[which, dst]


def journey_reachable(
    labels: np.ndarray,
    window_s: float,
    created_s: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    source_buffer_s: float,
    hop_hold_s: float,
    transit_s: float,
) -> np.ndarray:
    """Whether each packet has a journey (see the module docstring), shape ``(P,)``.

    ``labels``: :func:`contact_labels`; ``created_s``, ``src``, ``dst``: per packet.

    A journey leaves the source in some window ``k_d`` of ``[window(t_c), window(t_c + B)]``
    and arrives within ``transit_s`` of it. What happens after ``k_d`` depends only on
    ``(src, k_d)``, not on the packet, so one flood per source and departure window
    answers every packet of that source: packet ``p`` is reachable iff some departure window
    in its interval reaches its destination.
    """
    windows = labels.shape[0]
    out = np.zeros(created_s.size, dtype=bool)
    if created_s.size == 0:
        return out
    first = np.minimum((created_s / window_s).astype(np.int64), windows - 1)
    latest = np.minimum(
        np.floor((created_s + source_buffer_s) / window_s).astype(np.int64), windows - 1
    )
    hold_windows = int(np.floor(hop_hold_s / window_s)) + 1
    transit_windows = int(np.floor(transit_s / window_s)) + 1
    for source in np.unique(src):
        mine = np.flatnonzero(src == source)
        targets, target_of = np.unique(dst[mine], return_inverse=True)
        arrived = _flood_from(labels, int(source), targets, hold_windows, transit_windows)
        # any departure window in [first, latest] that reaches the target: prefix sums
        count = np.vstack([np.zeros((1, targets.size), np.int64), np.cumsum(arrived, axis=0)])
        hits = count[latest[mine] + 1, target_of] - count[first[mine], target_of]
        out[mine] = hits > 0
    return out


def _flood_from(
    labels: np.ndarray, source: int, targets: np.ndarray, hold_windows: int, transit_windows: int
) -> np.ndarray:
    """``arrived[k_d, j]``: a journey leaving ``source`` in window ``k_d`` reaches
    ``targets[j]`` within ``transit_windows`` windows, relays holding ``hold_windows``.

    All departure windows advance together; ``until[k_d, v]`` is the last window in which
    node ``v`` may still hold the copy that left in ``k_d`` (-1: it never had it)."""
    windows, n = labels.shape
    arrived = np.zeros((windows, targets.size), dtype=bool)
    until = np.full((windows, n), -1, dtype=np.int64)
    departures = np.arange(windows)
    until[departures, source] = departures  # the source sends in its departure window only
    alive = np.ones(windows, dtype=bool)
    for k in range(windows):
        lo = max(0, k - transit_windows + 1)
        active = lo + np.flatnonzero(alive[lo : k + 1])
        if active.size == 0:
            continue
        lab = labels[k]
        rows, cols = np.nonzero(until[active] >= k)
        if rows.size == 0:
            continue
        has = np.zeros((active.size, int(lab.max()) + 1), dtype=bool)
        has[rows, lab[cols]] = True
        reached = has[:, lab]  # (A, N): in a contact component that holds the copy
        arrived[active] |= reached[:, targets]
        done = arrived[active].all(axis=1)
        alive[active[done]] = False
        # A fresh hold needs a hop: a node alone in its component cannot receive the copy
        # again (in a larger one it can, from a neighbour, and the transit limit caps that).
        received = reached & (np.bincount(lab)[lab] >= 2)
        sub = until[active]
        until[active] = np.where(received, np.maximum(sub, k + hold_windows), sub)
    return arrived


def reachability_bounds(
    positions_at: Callable[[float], np.ndarray],
    duration_s: float,
    reach_m: float,
    instant_range_m: float,
    max_speed_mps: float,
    created_s: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    config: ReachabilityConfig,
    source_buffer_s: float,
) -> ReachabilityResult:
    """Both notions for every generated packet: the journey bound over links up to
    ``reach_m`` (the farthest any frame can be received) and the connectivity at the
    generation instant over links up to ``instant_range_m`` (the nominal range).
    ``source_buffer_s`` is the resolved source hold time (s)."""
    created_s = np.asarray(created_s, dtype=float)
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    instant = reachable_at_instants(positions_at, created_s, src, dst, instant_range_m)
    labels = contact_labels(positions_at, duration_s, reach_m, max_speed_mps, config.window_s)
    journey = journey_reachable(
        labels,
        config.window_s,
        created_s,
        src,
        dst,
        source_buffer_s,
        config.hop_hold_s,
        config.transit_s,
    )
    return ReachabilityResult(journey, instant)
