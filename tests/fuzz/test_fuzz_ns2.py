"""Property test: the trace reader's positions equal a brute-force setdest interpreter's.

Speeds from 1e-6 to 1e6 m/s, event times up to 1e9 s (and down to 1e-16 s), coordinates
up to 1e7 m, several nodes whose commands interleave. The tolerance is what the input's
own precision allows: rounding of the coordinates, plus the distance a node covers in a
few units in the last place of the largest time.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ugvnet.mobility.ns2_trace import TraceMobility

from .ns2_reference import Command, position, to_text

times = st.one_of(
    st.floats(0.0, 100.0),
    st.builds(lambda e: 10.0**e, st.floats(-16.0, 9.0)),
    st.sampled_from([0.0, 1.0, 2.220446049250313e-16, 1e9]),
)
speeds = st.one_of(
    st.just(0.0),
    st.builds(lambda e: 10.0**e, st.floats(-6.0, 6.0)),
)
coords = st.one_of(
    st.floats(-1e4, 1e4),
    st.floats(-1e7, 1e7),
    st.sampled_from([0.0, 1.0, -1.0]),
)


@st.composite
def traces(draw) -> list[Command]:
    n_nodes = draw(st.integers(1, 3))
    commands = []
    for node in range(n_nodes):  # every node appears, as the reader requires
        commands.append(Command(0.0, node, "X", (draw(coords),), True, len(commands)))
    for _ in range(draw(st.integers(0, 12))):
        node = draw(st.integers(0, n_nodes - 1))
        kind = draw(st.sampled_from(["dest", "dest", "dest", "X", "Y", "Z"]))
        initial = kind != "dest" and draw(st.booleans())
        t = 0.0 if initial else draw(times)
        if kind == "dest":
            values = (draw(coords), draw(coords), draw(speeds))
        else:
            values = (draw(coords),)
        commands.append(Command(t, node, kind, values, initial, len(commands)))
    order = draw(st.permutations(range(len(commands))))
    return [
        Command(c.time_s, c.node, c.kind, c.values, c.initial, order[i])
        for i, c in enumerate(commands)
    ]


@given(commands=traces(), fractions=st.lists(st.floats(0.0, 1.0), max_size=6))
def test_positions_equal_the_reference_interpreter(commands, fractions) -> None:
    mob = TraceMobility.from_text(to_text(commands))
    event_times = sorted({c.time_s for c in commands})
    queries = set(event_times)
    queries.update(np.nextafter(t, np.inf) for t in event_times)
    queries.update(f * mob.duration_s for f in fractions)
    queries.add(mob.duration_s)
    fastest = max((c.values[2] for c in commands if c.kind == "dest"), default=0.0)
    latest = max(mob.duration_s, 1.0)
    scale = max([1.0] + [abs(v) for c in commands for v in c.values[:2]])
    atol = 1e-12 * scale * (len(commands) + 1) + 8 * fastest * math.ulp(latest) * (
        len(commands) + 1
    )
    for t in sorted(q for q in queries if 0.0 <= q <= mob.duration_s):
        got = mob.positions(float(t))
        for node in range(mob.n_nodes):
            want = position(commands, node, float(t))
            assert np.allclose(got[node], want, rtol=0, atol=atol), (t, node, got[node], want)
