"""ns-2 setdest traces: ns-2 semantics on hand-written traces, round trips, clear errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.mobility.gauss_markov_mobility import GaussMarkovMobility
from ugvnet.mobility.ns2_trace import (
    TraceMobility,
    format_setdest,
    read_setdest,
    write_setdest,
)
from ugvnet.mobility.random_waypoint import RandomWaypoint
from ugvnet.mobility.static import PinnedMobility, StaticMobility


def test_setdest_semantics_follow_ns2() -> None:
    text = """\
# a comment, then what ns-2's setdest tool and BonnMotion write
$ns_ at 0.0 "$node_(0) setdest 100.0 0.0 10.0"
$node_(0) set X_ 0.0
$node_(0) set Y_ 0.0
$node_(0) set Z_ 0.0
$node_(1) set X_ 50.0
$node_(1) set Y_ 50.0
$god_ set-dist 0 1 2
$ns_ at 0.5 "$god_ set-dist 0 1 1"
$ns_ at 5.0 "$node_(0) setdest 50.0 50.0 5.0"
$ns_ at 2.0 "$node_(1) setdest 50.0 90.0 4.0"
$ns_ at 4.0 "$node_(1) setdest 80.0 50.0 0.0"
$ns_ at 20.0 "$node_(1) set X_ 0.0"
"""
    mob = TraceMobility.from_text(text, duration_s=30.0)
    assert mob.n_nodes == 2
    # Node 0: initial set lines apply before the t = 0 event even though they come later in
    # the file; heads +x at 10 m/s; at 5 s (50, 0) a new setdest replaces the leg: toward
    # (50, 50) at 5 m/s, arriving at 15 s, then resting.
    np.testing.assert_allclose(mob.positions(2.0)[0], [20.0, 0.0])
    np.testing.assert_allclose(mob.positions(10.0)[0], [50.0, 25.0])
    np.testing.assert_allclose(mob.positions(25.0)[0], [50.0, 50.0])
    np.testing.assert_allclose(mob.velocities(10.0)[0], [0.0, 5.0])
    np.testing.assert_allclose(mob.velocities(16.0)[0], [0.0, 0.0])
    # Node 1: rests at (50, 50), moves up at 4 m/s from 2 s, speed 0 at 4 s stops it at
    # (50, 58), and set X_ at 20 s jumps it to x = 0.
    np.testing.assert_allclose(mob.positions(1.0)[1], [50.0, 50.0])
    np.testing.assert_allclose(mob.positions(3.0)[1], [50.0, 54.0])
    np.testing.assert_allclose(mob.positions(10.0)[1], [50.0, 58.0])
    np.testing.assert_allclose(mob.positions(21.0)[1], [0.0, 58.0])


def test_duration_defaults_to_last_event_or_arrival() -> None:
    mob = TraceMobility.from_text('$node_(0) set X_ 0\n$ns_ at 1 "$node_(0) setdest 30 40 5"\n')
    assert mob.duration_s == pytest.approx(11.0)  # 1 s + 50 m / 5 m/s
    np.testing.assert_allclose(mob.positions(100.0)[0], [30.0, 40.0])


def _random_times(duration: float, n: int = 200) -> np.ndarray:
    return np.r_[0.0, duration, np.random.default_rng(99).uniform(0, duration, n)]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"speed_mps": 45.0},
        {"speed_mps": (1.0, 20.0), "pause_s": 7.5},
        {"speed_mps": (1.0, 20.0), "pause_s": 2.0, "steady_state": True},
    ],
)
def test_rwp_round_trip(tmp_path: Path, kwargs: dict) -> None:
    rwp = RandomWaypoint(25, np.random.default_rng(5), 200.0, **kwargs)
    path = tmp_path / "rwp.ns_movements"
    write_setdest(path, rwp)
    back = read_setdest(path, n_nodes=25, duration_s=200.0)
    for t in _random_times(200.0):
        np.testing.assert_allclose(back.positions(t), rwp.positions(t), rtol=0, atol=1e-6)


def test_sampled_motion_round_trip_writes_one_setdest_per_interval() -> None:
    gm = GaussMarkovMobility(6, np.random.default_rng(3), 30.0)
    text = format_setdest(gm)
    n_setdest = sum("setdest" in line for line in text.splitlines())
    assert n_setdest == 6 * 60  # every node moves in every 0.5 s interval
    back = TraceMobility.from_text(text, duration_s=30.0)
    for t in _random_times(30.0):
        np.testing.assert_allclose(back.positions(t), gm.positions(t), rtol=0, atol=1e-6)


class _Circle:
    """A curved motion that is neither sampled nor piecewise-linear (NodeMobility duck)."""

    n_nodes = 2
    duration_s = 10.0

    def positions(self, t: float) -> np.ndarray:
        return np.array([[np.cos(t), np.sin(t)], [t, 0.0]]) * 100.0

    def velocities(self, t: float) -> np.ndarray:
        return np.array([[-np.sin(t), np.cos(t)], [1.0, 0.0]]) * 100.0


def test_curved_motion_is_sampled_at_the_interval() -> None:
    back = TraceMobility.from_text(format_setdest(_Circle(), sample_interval_s=0.25))
    for k in range(41):  # exact at the sample instants
        np.testing.assert_allclose(
            back.positions(0.25 * k), _Circle().positions(0.25 * k), atol=1e-6
        )


def test_static_and_pinned_round_trip() -> None:
    rwp = RandomWaypoint(4, np.random.default_rng(1), 60.0)
    pinned = PinnedMobility(rwp, {0: (10.0, 20.0), 3: (30.0, 40.0)})
    back = TraceMobility.from_text(format_setdest(pinned), duration_s=60.0)
    for t in _random_times(60.0, 30):
        np.testing.assert_allclose(back.positions(t), pinned.positions(t), atol=1e-6)
    st = StaticMobility(np.array([[1.0, 2.0], [3.0, 4.0]]))
    text = format_setdest(st, duration_s=5.0)
    assert "setdest" not in text
    np.testing.assert_allclose(TraceMobility.from_text(text).positions(3.0), st.positions(0))


def test_written_lines_have_the_bonnmotion_form() -> None:
    text = format_setdest(RandomWaypoint(3, np.random.default_rng(0), 20.0))
    num = r"-?\d+\.\d{9}"
    init = re.compile(rf"^\$node_\(\d+\) set [XYZ]_ {num}$")
    event = re.compile(rf'^\$ns_ at {num} "\$node_\(\d+\) setdest {num} {num} {num}"$')
    lines = text.splitlines()
    assert all(init.match(line) or event.match(line) for line in lines)
    assert sum(bool(init.match(line)) for line in lines) == 9
    times = [float(line.split()[2]) for line in lines if event.match(line)]
    assert times == sorted(times)


@pytest.mark.parametrize(
    ("line", "why"),
    [
        ("$node_(0) set X_ abc", "number"),
        ('$ns_ at 1.0 "$node_(0) setdest 1 2"', "setdest"),
        ('$ns_ at 1.0 "$node_(0) setdest 1 2 -3"', "speed"),
        ('$ns_ at -1.0 "$node_(0) setdest 1 2 3"', "times"),
        ("set val(chan) Channel/WirelessChannel", "setdest"),
        ('$ns_ at 1.0 "$node_(0) setdest 1 2 inf"', "finite"),
    ],
)
def test_malformed_line_names_file_and_line(tmp_path: Path, line: str, why: str) -> None:
    path = tmp_path / "bad.tcl"
    path.write_text("$node_(0) set X_ 1.0\n\n" + line + "\n")
    with pytest.raises(InputError, match=why) as err:
        read_setdest(path)
    assert err.value.field == f"{path}:3"
    assert err.value.value == line


def test_unreadable_file_and_node_count_mismatch(tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        read_setdest(tmp_path / "missing.tcl")
    assert err.value.field == "mobility.path"
    path = tmp_path / "two.tcl"
    path.write_text("$node_(0) set X_ 1\n$node_(1) set X_ 2\n")
    with pytest.raises(InputError) as err:
        read_setdest(path, n_nodes=5)
    assert err.value.field == "nodes" and "2 nodes" in err.value.allowed
    with pytest.raises(InputError):
        TraceMobility.from_text("# nothing\n")


def test_tiny_event_times_do_not_leak_to_time_zero() -> None:
    # issue 16: this trace put node 1 at X = 1 already at t = 0
    text = '$node_(0) set X_ 0\n$node_(0) set X_ 0\n$ns_ at 2.22e-16 "$node_(1) set X_ 1"\n'
    mob = TraceMobility.from_text(text, duration_s=1.0)
    np.testing.assert_array_equal(mob.positions(0.0), [[0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_array_equal(mob.positions(1e-16), [[0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_array_equal(mob.positions(3e-16), [[0.0, 0.0], [1.0, 0.0]])


def test_a_slow_leg_does_not_move_another_node_early() -> None:
    # a leg of 1e-6 m/s arrives after 1e8 s; node 1's jump at 5 s stays at 5 s
    text = (
        '$node_(0) set X_ 0\n$ns_ at 0 "$node_(0) setdest 100 0 1e-6"\n'
        '$node_(1) set X_ 0\n$ns_ at 5 "$node_(1) set X_ 7"\n'
    )
    mob = TraceMobility.from_text(text)
    assert mob.duration_s == pytest.approx(1e8)
    np.testing.assert_allclose(mob.positions(4.999)[1], [0.0, 0.0])
    np.testing.assert_allclose(mob.positions(5.0)[1], [7.0, 0.0])
    np.testing.assert_allclose(mob.positions(5e7)[0], [50.0, 0.0])


def test_z_does_not_cancel_the_arrival() -> None:
    text = (
        '$node_(0) set X_ 0\n$ns_ at 0 "$node_(0) setdest 10 0 1"\n$ns_ at 5 "$node_(0) set Z_ 3"\n'
    )
    mob = TraceMobility.from_text(text, duration_s=100.0)
    np.testing.assert_allclose(mob.positions(50.0)[0], [10.0, 0.0])


@pytest.mark.parametrize(
    ("line", "why"),
    [
        ("$node_(0) set X_ 1e300", "coordinates within"),
        ('$ns_ at 1e300 "$node_(0) setdest 1 1 1"', "event times from 0 to"),
        ('$ns_ at 0 "$node_(0) setdest 100 0 1e-300"', "a speed of 0 or"),
        ('$ns_ at 0 "$node_(0) setdest 100 0 1e-320"', "a speed of 0 or"),
        ('$ns_ at 0 "$node_(0) setdest 100 0 1e7"', "a speed of 0 or"),
        ("$node_(99999999) set X_ 1", "node indices below"),
    ],
)
def test_values_beyond_the_documented_bounds_are_refused(line, why) -> None:
    with pytest.raises(InputError, match=why) as info:
        TraceMobility.from_text(line + "\n", source="t.ns2")
    assert info.value.field == "t.ns2:1"
