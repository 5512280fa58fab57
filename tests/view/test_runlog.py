"""The recorder changes nothing, and the saved run says what the simulator did."""

import numpy as np
import pytest

from ugvnet.netsim.runlog import CONTROL_KINDS, POSITION_TOLERANCE_M
from ugvnet.netsim.simulation import simulate
from ugvnet.view.runfile import positions_at, routes_at

from .scenarios import chain_run, held_route, mobile_config, mobile_run, mobile_truncated

_TIMING = {"wall_s", "events_per_s", "events"}


def test_recording_changes_no_result() -> None:
    result, _, _ = mobile_run("aodv")
    plain = simulate(mobile_config("aodv"))
    strip = lambda m: {k: v for k, v in m.items() if k not in _TIMING}  # noqa: E731
    assert strip(plain.metrics) == strip(result.metrics)
    assert plain.paths == result.paths


def test_keyframes_follow_the_simulators_positions() -> None:
    result, _, doc = mobile_run("aodv")
    times = np.random.default_rng(0).uniform(0.0, result.config.duration_s, 40)
    for t in times:
        err = np.hypot(*(positions_at(doc, t) - result.topology.positions(t)).T)
        assert err.max() <= POSITION_TOLERANCE_M + 0.01  # rounding to 1 cm


@pytest.mark.parametrize("t", [20.0, 45.0])
def test_sampled_route_is_the_route_the_routers_held(t: float) -> None:
    result, _, doc = mobile_run("aodv")
    truncated = mobile_truncated(t)
    for flow, (src, dst) in enumerate(result.flows):
        assert routes_at(doc, t)[flow] == held_route(truncated, src, dst, t)


def test_static_chain_hops_breaks_and_kinds() -> None:
    result, doc = chain_run()
    hops = list(zip(doc["hops"]["uid"], doc["hops"]["from"], doc["hops"]["to"], strict=True))
    expected = [(uid, s, r) for uid, path in result.paths.items() for _, s, r in path]
    assert sorted(hops) == sorted(expected)
    for path in result.paths.values():  # every packet walks the chain
        assert [(s, r) for _, s, r in path] == [(0, 1), (1, 2), (2, 3)]
    assert doc["breaks"]["t"] == []  # a static chain in range never breaks
    kinds = {CONTROL_KINDS[k] for k in doc["control"]["kind"]}
    assert {"hello", "rreq", "rrep"} <= kinds
    # the one discovery: node 0 originates the RREQ it sends first
    first = doc["control"]["kind"].index(1)
    assert doc["control"]["origin"][first] == doc["control"]["from"][first] == 0
    assert len(doc["delivered"]) == result.metrics["received"]
