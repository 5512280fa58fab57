"""The reachability bound is an upper bound of every protocol's PDR; the instantaneous
fraction is reported beside it and buffering protocols beat it."""

from __future__ import annotations

import numpy as np
import pytest

from ugvnet.netsim import reachability as reachability_module
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.metrics import reachability
from ugvnet.netsim.reachability import (
    LABEL_MEMO,
    LabelMemo,
    contact_labels,
    journey_reachable,
    reachable_at_instants,
)
from ugvnet.netsim.simulation import simulate

PROTOCOLS = ("aodv", "locpred", "locpred-let")

# Source 0 at the origin, destination 1 100 m away; 1 leaves (jumps out of range) at 10 s
# and comes back at 20 s. Node 2 is far from both and never relays.
GAP_TRACE = """\
$node_(0) set X_ 0
$node_(0) set Y_ 0
$node_(1) set X_ 100
$node_(1) set Y_ 0
$node_(2) set X_ 0
$node_(2) set Y_ 1000
$ns_ at 10 "$node_(1) set X_ 1000"
$ns_ at 20 "$node_(1) set X_ 100"
"""


def gap_config(tmp_path, protocol: str, **reach) -> dict:
    trace = tmp_path / "gap.ns2"
    trace.write_text(GAP_TRACE)
    return {
        "nodes": 3,
        "duration_s": 30.0,
        "mobility": {"model": "trace", "params": {"path": str(trace)}},
        "traffic": {"flows": [{"src": 0, "dst": 1}], "rate_pps": 1.0, "start_s": 1.0},
        "protocol": {"name": protocol},
        "reachability": reach,
    }


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_buffering_beats_the_instantaneous_fraction_but_not_the_bound(tmp_path, protocol):
    m = simulate(config_from_dict(gap_config(tmp_path, protocol))).metrics
    # 29 packets at t = 1, 2, ..., 29 s; 10 of them (t = 10..19) find the destination away
    assert m["sent"] == 29
    assert m["reachable_instant_frac"] == pytest.approx(19 / 29)
    # with a 30 s source buffer every packet can wait for the destination's return
    assert m["reachable_frac"] == pytest.approx(1.0)
    assert m["pdr"] <= m["reachable_frac"]
    assert m["pdr"] > m["reachable_instant_frac"]  # the old "bound" is beaten


def test_a_short_source_buffer_leaves_exactly_the_packets_that_cannot_wait(tmp_path):
    data = gap_config(tmp_path, "aodv")
    data["protocol"]["params"] = {"buffer_timeout_s": 5.0}  # the bound takes it from here
    res = simulate(config_from_dict(data))
    # Derived by hand: created at t, the packet may leave until t + 5 s; the destination
    # is in reach for t < 10 and from 20 s on, so t = 10..14 (5 of 29) cannot make it.
    assert res.metrics["reachable_frac"] == pytest.approx(24 / 29)
    assert res.metrics["pdr"] <= res.metrics["reachable_frac"]


def _reference(labels, window_s, created, src, dst, buffer_s, hold_s, transit_s) -> np.ndarray:
    """One packet and one departure window at a time, with explicit holder sets."""
    windows = labels.shape[0]
    hold_w = int(np.floor(hold_s / window_s)) + 1
    transit_w = int(np.floor(transit_s / window_s)) + 1
    out = []
    for t, s, d in zip(created, src, dst, strict=True):
        first = min(int(t / window_s), windows - 1)
        latest = min(int(np.floor((t + buffer_s) / window_s)), windows - 1)
        ok = False
        for depart in range(first, latest + 1):
            until = {int(s): depart}
            for k in range(depart, min(windows, depart + transit_w)):
                holders = {v for v, last in until.items() if last >= k}
                comps = {labels[k, v] for v in holders}
                for v in np.flatnonzero(np.isin(labels[k], list(comps))):
                    if np.count_nonzero(labels[k] == labels[k, v]) > 1:  # a hop exists
                        until[int(v)] = max(until.get(int(v), -1), k + hold_w)
                if labels[k, d] in comps:
                    ok = True
                    break
            if ok:
                break
        out.append(ok)
    return np.array(out)


def test_the_shared_floods_agree_with_a_per_packet_search() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        windows, n = int(rng.integers(1, 30)), int(rng.integers(2, 7))
        labels = rng.integers(0, n, size=(windows, n))
        labels -= labels.min(axis=1, keepdims=True)
        p = int(rng.integers(1, 12))
        created = rng.uniform(0, windows * 0.5, p)
        src = rng.integers(0, n, p)
        dst = (src + rng.integers(1, n, p)) % n
        args = (0.5, created, src, dst, float(rng.uniform(0, 3)), float(rng.uniform(0, 2)))
        transit = float(rng.uniform(0, 4))
        got = journey_reachable(labels, *args, transit)
        np.testing.assert_array_equal(got, _reference(labels, *args, transit))


@pytest.mark.parametrize("mobility", ["rwp", "gauss-markov"])
def test_no_protocol_exceeds_the_bound_and_its_premises_hold(mobility) -> None:
    """In the default scenario (shortened), every protocol's PDR stays below the bound, and
    the lifetime the bound assumes covers what the protocols actually did: no delivered
    packet waited at its source, at a relay or in transit longer than assumed."""
    for protocol in PROTOCOLS:
        cfg = config_from_dict(
            {"duration_s": 60.0, "mobility": {"model": mobility}, "protocol": {"name": protocol}}
        )
        res = simulate(cfg)
        m = res.metrics
        assert m["pdr"] <= m["reachable_frac"], protocol
        assert m["reachable_instant_frac"] is not None
        created = {g[0]: g[4] for g in res.generated}
        reach = cfg.reachability
        for uid in res.delivered_uids:
            hops = res.paths[uid]
            assert hops[0][0] - created[uid] <= 30.0  # AODV's buffer_timeout_s
            assert hops[-1][0] - hops[0][0] <= reach.transit_s
            assert all(
                b[0] - a[0] <= reach.hop_hold_s for a, b in zip(hops, hops[1:], strict=False)
            )


def _walk(n: int, seed: int, spacing_m: float | None = None):
    """positions_at(t) of ``n`` nodes moving on straight lines at up to 20 m/s; with
    ``spacing_m`` they start on a line exactly ``spacing_m`` apart and stand still."""
    rng = np.random.default_rng(seed)
    if spacing_m is not None:
        start = np.column_stack([np.arange(n) * spacing_m, np.zeros(n)])
        velocity = np.zeros((n, 2))
    else:
        start = rng.uniform(0, 1000, (n, 2))
        velocity = rng.uniform(-20, 20, (n, 2))
    return lambda t: start + velocity * t


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Rows of labels ``a`` and ``b`` (K, N) group the nodes alike (names aside)."""
    return bool(np.array_equal(a[:, :, None] == a[:, None, :], b[:, :, None] == b[:, None, :]))


def _root(parent: list[int], v: int) -> int:
    while parent[v] != v:
        v = parent[v]
    return v


def _contact_reference(positions_at, duration_s, reach_m, vmax, window_s) -> np.ndarray:
    """Union-find per window over the pairs within reach + 2 vmax w at either end."""
    windows = int(np.ceil(duration_s / window_s - 1e-9))
    radius = reach_m + 2 * vmax * window_s
    out = []
    for k in range(windows):
        near = np.zeros((0, 0), dtype=bool)
        for t in (k * window_s, min((k + 1) * window_s, duration_s)):
            pos = positions_at(t)
            d = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
            near = (d <= radius) | near if near.size else d <= radius
        parent = list(range(near.shape[0]))
        for u, v in zip(*np.nonzero(near), strict=True):
            parent[_root(parent, int(u))] = _root(parent, int(v))
        out.append([_root(parent, v) for v in range(near.shape[0])])
    return np.array(out)


@pytest.mark.parametrize("n", [30, 300])  # the dense search and the k-d tree
def test_contact_components_match_a_union_find_per_window(n) -> None:
    positions_at = _walk(n, seed=n)
    LABEL_MEMO.clear()
    got = contact_labels(positions_at, 5.0, 60.0, 20.0 * np.sqrt(2), 0.5)
    want = _contact_reference(positions_at, 5.0, 60.0, 20.0 * np.sqrt(2), 0.5)
    assert got.shape == (10, n)
    assert _same_partition(got, want)
    assert (got.min(axis=1) == 0).all()  # the flood sizes its tables by the largest label


@pytest.mark.parametrize("n", [40, 300])
def test_instant_components_agree_with_the_breadth_first_search(n) -> None:
    """The memoised components answer as the per-packet search of metrics.reachability,
    also for nodes exactly at the range (a chain of 100 m hops with range 100 m)."""
    rng = np.random.default_rng(n)
    for positions_at, range_m in ((_walk(n, seed=1), 90.0), (_walk(n, 2, spacing_m=100.0), 100.0)):
        times = np.repeat(rng.uniform(0, 20, 15), 2)  # repeated instants share a graph
        src = rng.integers(0, n, times.size)
        dst = (src + rng.integers(1, n, times.size)) % n
        LABEL_MEMO.clear()
        got = reachable_at_instants(positions_at, times, src, dst, range_m)
        np.testing.assert_array_equal(got, reachability(positions_at, times, src, dst, range_m))
    assert got.all()  # the chain connects every node, the boundary hops included


def test_runs_on_one_trace_reuse_its_labels_and_a_moved_node_does_not() -> None:
    positions_at = _walk(20, seed=3)
    LABEL_MEMO.clear()
    first = contact_labels(positions_at, 10.0, 150.0, 30.0, 0.5)
    again = contact_labels(positions_at, 10.0, 150.0, 30.0, 0.5)
    assert (LABEL_MEMO.misses, LABEL_MEMO.hits) == (1, 1)
    np.testing.assert_array_equal(first, again)
    with pytest.raises(ValueError):
        again[0, 0] = 5  # shared between runs: read-only

    def moved(t: float) -> np.ndarray:
        pos = positions_at(t).copy()
        pos[7, 0] += 1e-9
        return pos

    contact_labels(moved, 10.0, 150.0, 30.0, 0.5)
    contact_labels(positions_at, 10.0, 150.0, 31.0, 0.5)  # another speed: another radius
    assert (LABEL_MEMO.misses, LABEL_MEMO.hits) == (3, 1)


def test_the_memo_evicts_the_oldest_entries_beyond_its_size() -> None:
    memo = LabelMemo(max_bytes=2 * 800)
    arrays = [np.full(100, i, dtype=np.int64) for i in range(3)]  # 800 bytes each
    keys = [memo.key("t", a) for a in arrays]
    for key, a in zip(keys, arrays, strict=True):
        memo.get_or_compute(key, lambda a=a: a.copy())
    memo.get_or_compute(keys[2], lambda: np.zeros(100, dtype=np.int64))  # a hit
    assert (memo.hits, memo.misses) == (1, 3)
    got = memo.get_or_compute(keys[0], lambda: np.full(100, 9, dtype=np.int64))
    assert memo.misses == 4 and got[0] == 9  # evicted: computed again
    memo.get_or_compute(memo.key("big", arrays[0]), lambda: np.zeros(1000))  # too big to keep
    memo.get_or_compute(memo.key("big", arrays[0]), lambda: np.zeros(1000))
    assert memo.misses == 6


@pytest.mark.parametrize("pending_pairs", [1, 7, 1000])
def test_labelling_in_groups_of_windows_gives_the_union_find_components(
    monkeypatch, pending_pairs
) -> None:
    # groups of a single window (1), groups that cut through a sample's pairs (7), and some
    monkeypatch.setattr(reachability_module, "MAX_PENDING_PAIRS", pending_pairs)
    for n in (30, 300):  # the dense search (blocks of samples) and the k-d tree (one sample)
        positions_at = _walk(n, seed=n)
        LABEL_MEMO.clear()
        got = contact_labels(positions_at, 5.0, 60.0, 20.0 * np.sqrt(2), 0.5)
        want = _contact_reference(positions_at, 5.0, 60.0, 20.0 * np.sqrt(2), 0.5)
        assert _same_partition(got, want) and (got.min(axis=1) == 0).all()
        rng = np.random.default_rng(n)
        times = np.repeat(rng.uniform(0, 20, 15), 2)
        src = rng.integers(0, n, times.size)
        dst = (src + rng.integers(1, n, times.size)) % n
        LABEL_MEMO.clear()
        got = reachable_at_instants(positions_at, times, src, dst, 90.0)
        np.testing.assert_array_equal(got, reachability(positions_at, times, src, dst, 90.0))


def test_the_labels_memory_does_not_grow_with_the_number_of_windows() -> None:
    # 300 nodes all within reach of each other: 44 850 pairs a sample, each in two windows.
    # Holding every window's pairs at once (and SciPy's copies of that graph) peaked at
    # 182 MB here for 40 windows (tracemalloc), and grew with the duration; in groups of
    # MAX_PENDING_PAIRS it is 32 MB, whatever the duration.
    import tracemalloc

    positions_at = _walk(300, seed=4)
    LABEL_MEMO.clear()
    tracemalloc.start()
    try:
        labels = contact_labels(positions_at, 20.0, 5000.0, 20.0 * np.sqrt(2), 0.5)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        LABEL_MEMO.clear()
    assert labels.shape == (40, 300) and not labels.any()  # one component per window
    assert peak < 50 * 2**20, peak / 2**20
