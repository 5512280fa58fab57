import numpy as np
import pytest

from ugvnet.mobility.base import SampledMobility
from ugvnet.mobility.registry import build
from ugvnet.netsim.topology import PositionTable


@pytest.fixture(scope="module")
def rwp():
    return build("rwp", 60, (0.0, 2000.0, 0.0, 1500.0), 50.0, np.random.default_rng(4))


def test_positions_match_the_mobility_model_exactly(rwp) -> None:
    table = PositionTable(rwp, 50.0, 0.1, 250.0)
    for t in np.random.default_rng(0).uniform(0, 50, 200):
        np.testing.assert_allclose(table.positions(t), rwp.positions(t), atol=1e-7)


def test_grid_neighbours_equal_brute_force_distances(rwp) -> None:
    table = PositionTable(rwp, 50.0, 0.1, 250.0, search="grid")
    rng = np.random.default_rng(1)
    for t, sender in zip(rng.uniform(0, 50, 300), rng.integers(0, 60, 300), strict=True):
        pos = rwp.positions(t)
        d = np.hypot(*(pos - pos[sender]).T)
        expected = np.flatnonzero((d <= 250.0) & (np.arange(60) != sender))
        nodes, dist = table.in_reach(int(sender), float(t), 250.0)
        np.testing.assert_array_equal(nodes, expected)
        np.testing.assert_allclose(dist, d[expected], atol=1e-7)
        assert table.distance(int(sender), int(expected[0]) if expected.size else 0, t) == (
            pytest.approx(d[expected[0]] if expected.size else d[0], abs=1e-7)
        )


def test_grid_and_all_pairs_search_agree(rwp) -> None:
    grid = PositionTable(rwp, 50.0, 0.1, 250.0, search="grid")
    brute = PositionTable(rwp, 50.0, 0.1, 250.0, search="all")
    rng = np.random.default_rng(2)
    for t, sender in zip(rng.uniform(0, 50, 200), rng.integers(0, 60, 200), strict=True):
        a = grid.in_reach(int(sender), float(t), 250.0)
        b = brute.in_reach(int(sender), float(t), 250.0)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_allclose(a[1], b[1])


def test_grid_candidates_are_local() -> None:
    # 400 static nodes on a 20 x 20 lattice 100 m apart: a sender's candidates are the
    # nodes of at most 3 x 3 cells of side 250 m, far fewer than all nodes
    xs, ys = np.meshgrid(np.arange(20) * 100.0, np.arange(20) * 100.0)
    pos = np.column_stack([xs.ravel(), ys.ravel()])
    table = PositionTable(
        SampledMobility(np.array([0.0]), pos[None]), 10.0, 0.1, 250.0, search="grid"
    )
    assert table.n_segments == 400 and table.max_speed_mps == 0.0  # one rest segment each
    assert len(table.candidates(210, 5.0)) <= 81
    nodes, _ = table.in_reach(210, 5.0, 250.0)
    d = np.hypot(*(pos - pos[210]).T)
    np.testing.assert_array_equal(nodes, np.flatnonzero((d <= 250.0) & (d > 0)))


def test_all_pairs_reach_reused_between_segment_changes_equals_a_fresh_computation(
    rwp,
) -> None:
    """The all-pairs search keeps every node's segment while none changes segment; at
    and around the instants where one does (to the last ulp) and in between, its nodes
    and distances are bit for bit those of a table that has never answered a query."""
    from ugvnet.mobility.ns2_trace import mobility_segments

    starts = np.unique(np.asarray(mobility_segments(rwp, 50.0, 0.1).start_s, dtype=float))
    starts = starts[(starts > 0.0) & (starts < 50.0)][:40]
    around = np.concatenate(
        [starts, np.nextafter(starts, -np.inf), np.nextafter(starts, np.inf), starts + 0.013]
    )
    times = np.sort(np.concatenate([around, np.random.default_rng(5).uniform(0, 50, 40)]))
    reused = PositionTable(rwp, 50.0, 0.1, 250.0, search="all")
    senders = np.random.default_rng(6).integers(0, 60, times.size)
    hits = 0
    for t, sender in zip(times.tolist(), senders.tolist(), strict=True):
        hits += reused._rank(t) == reused._seg_rank  # a query the kept segments answer
        nodes, dist = reused.in_reach(sender, t, 250.0)
        fresh_nodes, fresh_dist = PositionTable(rwp, 50.0, 0.1, 250.0, search="all").in_reach(
            sender, t, 250.0
        )
        np.testing.assert_array_equal(nodes, fresh_nodes)
        assert dist.tobytes() == fresh_dist.tobytes()
    assert hits > times.size // 4  # the reuse was exercised, not only recomputation


@pytest.mark.parametrize(
    ("node", "n_nodes", "jump_s", "after_s", "duration_s"),
    [
        (1, 2, 0.0, 2.220446049250313e-16, 100.0),  # one ulp of 1.0 after the start
        (999, 1000, 1000.0, 1e-5, 1e9),  # 1e-5 s is below one ulp of 999 x 1e9
    ],
)
def test_segments_closer_than_a_float_key_ulp_stay_apart(
    node, n_nodes, jump_s, after_s, duration_s
) -> None:
    from tests.fuzz.ns2_reference import Command, position, to_text

    from ugvnet.mobility.ns2_trace import TraceMobility

    commands = [Command(0.0, i, "X", (0.0,), True, i) for i in range(n_nodes)]
    commands += [
        Command(jump_s, node, "X", (7.0,), jump_s == 0.0, n_nodes),
        Command(jump_s + after_s, node, "X", (9.0,), False, n_nodes + 1),
    ]
    table = PositionTable(TraceMobility.from_text(to_text(commands)), duration_s, 0.1, 250.0)
    for t in (jump_s, jump_s + after_s / 2, jump_s + after_s):
        want = position(commands, node, t)
        assert tuple(table.positions(t)[node]) == want, t
        assert table.distance(0, node, t) == want[0]
        assert table.distance(node, 0, t) == abs(want[0])


def test_nodes_in_reach_equal_brute_force_distances_in_time_order() -> None:
    """The list path (epoch candidates, plain-Python distances) finds exactly the nodes
    that the mobility model's own positions put within reach, at 45 m/s across epochs."""
    mob = build("rwp", 80, (0.0, 2000.0, 0.0, 1500.0), 45.0, np.random.default_rng(7))
    table = PositionTable(mob, 30.0, 0.1, 250.0, search="all")
    assert table._continuous  # Random Waypoint legs: the candidate path, not the fallback
    rng = np.random.default_rng(8)
    times = np.sort(rng.uniform(0, 30, 1500))
    for t, sender in zip(times.tolist(), rng.integers(0, 80, times.size).tolist(), strict=True):
        pos = mob.positions(t)
        d = np.hypot(*(pos - pos[sender]).T)
        expected = np.flatnonzero((d <= 250.0) & (np.arange(80) != sender)).tolist()
        assert table.nodes_in_reach(sender, t, 250.0) == expected
        assert (
            table.nodes_in_reach(sender, t, 120.0) == table.in_reach(sender, t, 120.0)[0].tolist()
        )


def test_nodes_in_reach_is_in_reach_out_of_time_order(rwp) -> None:
    table = PositionTable(rwp, 50.0, 0.1, 250.0, search="all")
    fresh = PositionTable(rwp, 50.0, 0.1, 250.0, search="all")
    rng = np.random.default_rng(9)
    for t, sender in zip(
        rng.uniform(0, 50, 400).tolist(), rng.integers(0, 60, 400).tolist(), strict=True
    ):
        assert (
            table.nodes_in_reach(sender, t, 250.0) == fresh.in_reach(sender, t, 250.0)[0].tolist()
        )


def test_nodes_in_reach_at_exactly_the_range() -> None:
    # static nodes at 250 m (exactly in reach, the borderline path) and one ulp beyond it
    pos = np.array([[0.0, 0.0], [250.0, 0.0], [0.0, np.nextafter(250.0, 1e3)], [100.0, 100.0]])
    table = PositionTable(SampledMobility(np.array([0.0]), pos[None]), 10.0, 0.1, 250.0)
    assert table.nodes_in_reach(0, 5.0, 250.0) == [1, 3]
    assert table.nodes_in_reach(2, 5.0, 250.0) == [3]


def test_nodes_in_reach_after_a_trace_jump() -> None:
    """A trace's ``set X_`` moves a node without travelling: the epoch's speed bound does
    not hold, and the answer must still be that of the positions."""
    from ugvnet.mobility.ns2_trace import TraceMobility

    text = "\n".join(
        [
            "$node_(0) set X_ 0.0",
            "$node_(0) set Y_ 0.0",
            "$node_(1) set X_ 1000.0",
            "$node_(1) set Y_ 0.0",
            '$ns_ at 0.5 "$node_(1) set X_ 100.0"',
        ]
    )
    table = PositionTable(TraceMobility.from_text(text), 2.0, 0.1, 250.0, search="all")
    assert table.nodes_in_reach(0, 0.25, 250.0) == []
    assert table.nodes_in_reach(0, 0.75, 250.0) == [1]
