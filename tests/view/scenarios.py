"""Small runs shared by the view tests (each simulated once per test session)."""

from __future__ import annotations

from functools import cache

from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.runlog import RunRecorder, saved_run
from ugvnet.netsim.simulation import RunResult, build_mobility, random_streams, simulate

#: A mobile multi-hop scenario: 25 nodes at 20 m/s on 1000 x 800 m, range 250 m.
MOBILE = {
    "nodes": 25,
    "duration_s": 70.0,
    "seed": 3,
    "area": {"width_m": 1000.0, "height_m": 800.0},
    "mobility": {"model": "rwp", "params": {"speed_mps": 20.0}},
    "traffic": {"flows": [{"src": 0, "dst": 1}, {"src": 2, "dst": 3}], "stop_s": 65.0},
}


def mobile_config(protocol: str = "aodv", duration_s: float | None = None):
    data = {**MOBILE, "protocol": {"name": protocol}}
    if duration_s is not None:
        data["duration_s"] = duration_s
        # the traffic stops where the full run's does, or at the truncated end
        stop = min(MOBILE["traffic"]["stop_s"], duration_s)
        data["traffic"] = {**MOBILE["traffic"], "stop_s": stop}
    return config_from_dict(data)


@cache
def mobile_run(protocol: str = "aodv") -> tuple[RunResult, RunRecorder, dict]:
    """The recorded 70 s run and its saved-run document."""
    cfg = mobile_config(protocol)
    recorder = RunRecorder()
    result = simulate(cfg, recorder=recorder)
    return result, recorder, saved_run(result, recorder)


@cache
def mobile_truncated(until_s: float, protocol: str = "aodv") -> RunResult:
    """The same run (same motion, flows, traffic stop) ended at ``until_s``: its routers'
    final tables are what the routers held at ``until_s`` in the full run."""
    full = mobile_config(protocol)
    mobility = build_mobility(full, random_streams(full.seed)["mobility"])
    return simulate(mobile_config(protocol, until_s), mobility=mobility)


def held_route(result: RunResult, src: int, dst: int, now_s: float) -> list[int]:
    """The route of (src, dst) in ``result``'s routers at ``now_s``: next hops of valid
    entries from the source on, stopping where none is held (or at a loop)."""
    route = [src]
    node = src
    while node != dst:
        entry = result.routers[node].routes.get(dst, now_s)
        if entry is None or not entry.is_valid(now_s) or entry.next_hop in route:
            break
        node = entry.next_hop
        route.append(node)
    return route


#: Four static nodes 200 m apart on a line (range 250 m): 0 - 1 - 2 - 3, flow 0 -> 3.
CHAIN = {
    "nodes": 4,
    "duration_s": 6.0,
    "seed": 1,
    "area": {"width_m": 800.0, "height_m": 200.0},
    "mobility": {
        "model": "static",
        "params": {"positions": [[100.0, 100.0], [300.0, 100.0], [500.0, 100.0], [700.0, 100.0]]},
    },
    "traffic": {"flows": [{"src": 0, "dst": 3}], "rate_pps": 2.0},
}


@cache
def chain_run() -> tuple[RunResult, dict]:
    cfg = config_from_dict(CHAIN)
    recorder = RunRecorder()
    result = simulate(cfg, recorder=recorder)
    return result, saved_run(result, recorder)
