"""Run metrics: what was sent, delivered, dropped and spent, and the reachability bound.

Definitions (docs/netsim.md has the full list):

- ``pdr`` = distinct data packets delivered to their destination / data packets generated
  by the CBR sources (the paper's §5.2 PDR).
- ``delay_ms_*``: end-to-end delay of delivered packets from generation (includes the wait
  for route discovery); ``delay_ms_*_excl_discovery``: from the source's first transmission
  of the packet (:meth:`MetricsCollector.first_transmission`) — the paper's E2E delay,
  which excludes route discovery.
- ``hops_*``: link traversals of each delivered packet.
- ``control_packets`` / ``control_bytes``: routing messages put on the air (each hop counts;
  MAC retries do not) and their IP bytes; ``overhead_per_delivered`` their ratio to
  delivered data packets.
- ``drops``: data-packet drops by :class:`~ugvnet.routing.base.DropReason` (every reason
  is present, zero if none), plus any other reason a protocol or the link layer counted
  (``queue_expired``: the ``dcf`` queue lifetime).
- ``reachable_frac``: the reachability bound, the fraction of generated packets for which
  a journey from source to destination exists within the packet's lifetime
  (:mod:`ugvnet.netsim.reachability`); no protocol's PDR exceeds it.
- ``reachable_instant_frac``: fraction of packet generation instants at which the
  destination was connected to the source in the unit-disk graph of that instant (range
  ``R``; for the Rician channel its calibrated range), computed by :func:`reachability`.
  Buffering protocols can beat it: it is not a bound.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from ugvnet.routing.base import DataPacket, DropReason

PERCENTILES = (50, 90, 95, 99)


class MetricsCollector:
    """Counts everything the driver and link layer observe during one run."""

    def __init__(self, record_paths: bool = True) -> None:
        self.record_paths = record_paths
        # (uid, flow, src, dst, created_s) of every generated packet, in generation order
        self.generated: list[tuple[int, int, int, int, float]] = []
        self.delivered: dict[int, tuple[float, float, float | None, int]] = {}
        self.duplicate_deliveries = 0
        self.misdeliveries = 0
        self.drops: Counter[str] = Counter()
        self.dropped_uids: set[int] = set()
        self.paths: dict[int, list[tuple[float, int, int]]] = {}
        # (t_s, node, uid, reason) of every data-packet drop, when paths are recorded
        self.drop_events: list[tuple[float, int, int, str]] = []
        self.hop_counts: dict[int, int] = {}
        # uid -> when its source first put it on the air (s): a measurement, so it is kept
        # here and not in the packet header (which only routers change)
        self.first_tx_s: dict[int, float] = {}
        self.data_tx = 0
        self.control_tx = 0
        self.control_bytes = 0
        self.frames_on_air = 0
        self.receptions = 0
        self.unicast_failed_attempts = 0
        self.link_failures = 0
        self.collisions = 0
        self.control_ttl_drops = 0
        self.control_queue_drops = 0

    # ----------------------------------------------------------------- observations
    def generate(self, packet: DataPacket) -> None:
        """The application generated ``packet``."""
        self.generated.append((packet.uid, packet.flow, packet.src, packet.dst, packet.created_s))
        if self.record_paths:
            self.paths[packet.uid] = []
        self.hop_counts[packet.uid] = 0

    def hop(self, packet: DataPacket, sender: int, receiver: int, t_s: float) -> None:
        """``packet`` crossed the link ``sender -> receiver`` in a transmission that started
        at ``t_s`` (when the reception was decided)."""
        uid = packet.uid
        self.hop_counts[uid] = self.hop_counts.get(uid, 0) + 1
        if self.record_paths:
            self.paths.setdefault(uid, []).append((t_s, sender, receiver))

    def first_transmission(self, uid: int, t_s: float) -> None:
        """The source of packet ``uid`` put it on the air at ``t_s``; only the first time
        counts (a source sends a packet again after a failed transmission)."""
        if uid not in self.first_tx_s:
            self.first_tx_s[uid] = t_s

    def deliver(self, packet: DataPacket, node: int, t_s: float) -> None:
        """A router delivered ``packet`` to the application of ``node`` at ``t_s``."""
        if node != packet.dst:
            self.misdeliveries += 1
            return
        if packet.uid in self.delivered:
            self.duplicate_deliveries += 1
            return
        self.delivered[packet.uid] = (
            t_s,
            packet.created_s,
            self.first_tx_s.get(packet.uid),
            self.hop_counts.get(packet.uid, 0),
        )

    def drop(self, packet: DataPacket, reason: DropReason | str, node: int, t_s: float) -> None:
        """``packet`` was discarded at ``node`` for ``reason``."""
        self.drops[str(reason)] += 1
        self.dropped_uids.add(packet.uid)
        if self.record_paths:
            self.drop_events.append((t_s, node, packet.uid, str(reason)))

    # ----------------------------------------------------------------- summary
    def summary(
        self, reachable: np.ndarray | None = None, reachable_instant: np.ndarray | None = None
    ) -> dict[str, Any]:
        """The run's metrics as a JSON-able dict (see the module docstring).

        ``reachable`` (the journey bound) and ``reachable_instant`` are booleans per
        generated packet (generation order).
        """
        sent = len(self.generated)
        received = len(self.delivered)
        rec = list(self.delivered.values())
        delay = np.array([r[0] - r[1] for r in rec], dtype=float) * 1e3
        delay_tx = np.array([r[0] - r[2] for r in rec if r[2] is not None], dtype=float) * 1e3
        hops = np.array([r[3] for r in rec], dtype=float)
        out: dict[str, Any] = {
            "sent": sent,
            "received": received,
            "pdr": received / sent if sent else 0.0,
        }
        out.update(_stats("delay_ms", delay))
        out.update(_stats("delay_ms", delay_tx, suffix="_excl_discovery"))
        out["hops_mean"] = float(hops.mean()) if hops.size else None
        out["hops_max"] = int(hops.max()) if hops.size else None
        out["hops_histogram"] = {
            str(int(h)): int(c) for h, c in zip(*np.unique(hops, return_counts=True), strict=True)
        }
        out["control_packets"] = self.control_tx
        out["control_bytes"] = self.control_bytes
        out["overhead_per_delivered"] = self.control_tx / received if received else None
        out["overhead_bytes_per_delivered"] = self.control_bytes / received if received else None
        out["data_transmissions"] = self.data_tx
        out["frames_on_air"] = self.frames_on_air
        out["receptions"] = self.receptions
        out["drops"] = {reason.value: int(self.drops.get(reason.value, 0)) for reason in DropReason}
        for reason, count in self.drops.items():  # reasons a protocol added
            out["drops"].setdefault(reason, int(count))
        out["link"] = {
            "unicast_failed_attempts": self.unicast_failed_attempts,
            "link_failures": self.link_failures,
            "collisions": self.collisions,
            "control_queue_drops": self.control_queue_drops,
            "control_ttl_drops": self.control_ttl_drops,
            "duplicate_deliveries": self.duplicate_deliveries,
            "misdeliveries": self.misdeliveries,
        }
        # neither delivered nor dropped when the run ended (in a queue, buffer or in flight)
        out["pending_at_end"] = sent - received - len(self.dropped_uids - self.delivered.keys())
        out["reachable_frac"] = (
            float(np.mean(reachable)) if reachable is not None and reachable.size else None
        )
        out["reachable_instant_frac"] = (
            float(np.mean(reachable_instant))
            if reachable_instant is not None and reachable_instant.size
            else None
        )
        out["pdr_of_reachable_bound"] = (
            out["pdr"] / out["reachable_frac"] if out["reachable_frac"] else None
        )
        out["flows"] = self._flows(reachable)
        for f, inst in zip(out["flows"], self._flows(reachable_instant), strict=True):
            f["reachable_instant_frac"] = inst["reachable_frac"]
        return out

    def _flows(self, reachable: np.ndarray | None) -> list[dict[str, Any]]:
        flows: dict[int, dict[str, Any]] = {}
        for i, (uid, flow, src, dst, _created) in enumerate(self.generated):
            f = flows.setdefault(
                flow, {"flow": flow, "src": src, "dst": dst, "sent": 0, "received": 0, "_r": 0}
            )
            f["sent"] += 1
            f["received"] += uid in self.delivered
            if reachable is not None:
                f["_r"] += bool(reachable[i])
        result = []
        for flow in sorted(flows):
            f = flows[flow]
            r = f.pop("_r")
            f["pdr"] = f["received"] / f["sent"]
            f["reachable_frac"] = r / f["sent"] if reachable is not None else None
            result.append(f)
        return result


def _stats(name: str, values: np.ndarray, suffix: str = "") -> dict[str, float | None]:
    out: dict[str, float | None] = {f"{name}_mean{suffix}": None}
    for p in PERCENTILES:
        out[f"{name}_p{p}{suffix}"] = None
    out[f"{name}_max{suffix}"] = None
    if values.size:
        out[f"{name}_mean{suffix}"] = float(values.mean())
        for p, v in zip(PERCENTILES, np.percentile(values, PERCENTILES), strict=True):
            out[f"{name}_p{p}{suffix}"] = float(v)
        out[f"{name}_max{suffix}"] = float(values.max())
    return out


#: Up to this many nodes the reachability test uses a dense adjacency matrix and a
#: vectorised breadth-first search; above it, a k-d tree and sparse connected components.
DENSE_REACHABILITY_MAX_NODES = 256


def component_labels(positions_m: np.ndarray, range_m: float) -> np.ndarray:
    """Connected-component label of each node in the unit-disk graph of ``positions_m``
    (N, 2): nodes are linked when at most ``range_m`` apart (k-d tree + sparse graph)."""
    n = positions_m.shape[0]
    from scipy.sparse import coo_matrix  # here: every configuration load imports this module
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(positions_m).query_pairs(range_m, output_type="ndarray")
    graph = coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n)
    )
    return connected_components(graph, directed=False)[1]


def reachable_set(positions_m: np.ndarray, range_m: float, src: int) -> np.ndarray:
    """Boolean (N,): which nodes a breadth-first search from ``src`` reaches over links of
    length <= ``range_m`` (dense adjacency, one vectorised step per BFS level)."""
    z = positions_m[:, 0] + 1j * positions_m[:, 1]
    adj = np.abs(z[:, None] - z[None, :]) <= range_m
    reached = np.zeros(z.size, dtype=bool)
    reached[src] = True
    frontier = reached.copy()
    while True:
        new = adj[frontier].any(axis=0) & ~reached
        if not new.any():
            return reached
        reached |= new
        frontier = new


def reachability(
    positions_at, times_s: np.ndarray, src: np.ndarray, dst: np.ndarray, range_m: float
) -> np.ndarray:
    """Whether ``dst[i]`` is connected to ``src[i]`` over links of length <= ``range_m`` at
    ``times_s[i]`` (the best any routing protocol could do on this mobility).

    ``positions_at(t)`` returns all positions at ``t``, shape ``(N, 2)``. One graph per
    distinct instant (and source, for the dense search).
    """
    out = np.zeros(len(times_s), dtype=bool)
    cache: dict[tuple[float, int], np.ndarray] = {}
    for i, t in enumerate(np.asarray(times_s, dtype=float).tolist()):
        pos = None
        s, d = int(src[i]), int(dst[i])
        key = (t, s)
        reached = cache.get(key)
        if reached is None:
            pos = positions_at(t)
            if pos.shape[0] <= DENSE_REACHABILITY_MAX_NODES:
                reached = reachable_set(pos, range_m, s)
            else:
                labels = component_labels(pos, range_m)
                reached = labels == labels[s]
            cache[key] = reached
        out[i] = reached[d]
    return out
