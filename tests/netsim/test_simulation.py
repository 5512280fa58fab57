"""End-to-end runs of the simulator with a fake static-route router."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import shortest_path

from ugvnet.mobility.ns2_trace import read_setdest
from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import OutputConfig, config_from_dict
from ugvnet.netsim.metrics import component_labels, reachability, reachable_set
from ugvnet.netsim.services import NodeService
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.base import LocationEstimate

from .fakes import StaticRouteRouter, chain_routes
from .pcapread import header_checksum_ok, read_pcap

VOLATILE = ("wall_s", "events_per_s")


def chain(k: int, spacing: float = 200.0, duration: float = 10.0) -> StaticMobility:
    return StaticMobility(np.column_stack([np.arange(k) * spacing, np.zeros(k)]), duration)


def beacon_factory(routes, beacon_s=1.0):
    return lambda a, p: StaticRouteRouter(a, {"next_hop": routes, "beacon_s": beacon_s})


@pytest.mark.parametrize("k", [2, 3, 5, 8])
def test_static_chain_delivers_everything_over_k_minus_1_hops(k: int) -> None:
    cfg = config_from_dict(
        {"nodes": k, "duration_s": 10.0, "traffic": {"flows": [{"src": 0, "dst": k - 1}]}}
    )
    res = simulate(cfg, mobility=chain(k), router_factory=beacon_factory(chain_routes(k)))
    m = res.metrics
    assert m["sent"] == 36  # 4 packets/s from t = 1 s to 10 s
    assert m["pdr"] == 1.0
    assert m["hops_histogram"] == {str(k - 1): 36}
    assert m["reachable_frac"] == 1.0
    for uid in res.delivered_uids:
        assert [hop[1:] for hop in res.paths[uid]] == [(i, i + 1) for i in range(k - 1)]


def rwp_config(tmp_path, name: str, seed: int = 3, nodes: int = 20):
    return config_from_dict(
        {
            "nodes": nodes,
            "duration_s": 20.0,
            "seed": seed,
            "mobility": {"model": "rwp", "params": {"speed_mps": 20.0}},
            "area": {"width_m": 600.0, "height_m": 600.0},
            "traffic": {"pairs": 3},
            "outputs": {"pcap": str(tmp_path / f"{name}.pcap")},
        }
    )


def oracle_factory(n: int):
    """Next hop = first node on a static all-pairs path over the full graph (it does not
    follow the motion: packets get lost, which exercises the failure paths)."""
    return lambda a, p: StaticRouteRouter(
        a, {"next_hop": {(i, j): j for i in range(n) for j in range(n) if i != j}, "beacon_s": 0.5}
    )


def test_same_seed_gives_identical_metrics_and_pcap(tmp_path) -> None:
    runs = [
        simulate(rwp_config(tmp_path, name), router_factory=oracle_factory(20)) for name in "ab"
    ]
    a, b = (dict(r.metrics) for r in runs)
    for key in VOLATILE:
        a.pop(key), b.pop(key)
    assert a == b
    assert (tmp_path / "a.pcap").read_bytes() == (tmp_path / "b.pcap").read_bytes()
    other = simulate(rwp_config(tmp_path, "c", seed=4), router_factory=oracle_factory(20))
    assert (tmp_path / "c.pcap").read_bytes() != (tmp_path / "a.pcap").read_bytes()
    assert other.metrics["sent"] > 0


def test_grid_and_all_pairs_neighbour_search_give_the_same_run(tmp_path) -> None:
    cfg = rwp_config(tmp_path, "g").model_copy(update={"outputs": OutputConfig()})
    runs = [
        simulate(cfg, router_factory=oracle_factory(20), neighbour_search=search).metrics
        for search in ("grid", "all")
    ]
    for m in runs:
        for key in VOLATILE:
            m.pop(key)
    assert runs[0] == runs[1]
    assert runs[0]["receptions"] > 1000


def test_pcap_holds_every_frame_with_valid_headers(tmp_path) -> None:
    res = simulate(rwp_config(tmp_path, "p"), router_factory=oracle_factory(20))
    linktype, records = read_pcap(tmp_path / "p.pcap")
    m = res.metrics
    assert linktype == 1
    assert len(records) == m["control_packets"] + m["data_transmissions"]
    assert all(header_checksum_ok(r.ip_header) for r in records)
    times = [r.t_s for r in records]
    assert times == sorted(times)
    control = [r for r in records if r.dport == 654]
    data = [r for r in records if r.dport == 9]
    assert len(control) == m["control_packets"] and len(data) == m["data_transmissions"]
    assert all(r.sport == 654 and r.payload == b"\x05\x00\x00\x00" for r in control)
    assert all(r.dst_ip == "255.255.255.255" and r.dst_mac == b"\xff" * 6 for r in control)
    # node i is 10.0.0.(i+1) and its MAC ends with its address
    for r in control:
        assert r.src_mac == b"\x02\x00" + bytes(int(x) for x in r.src_ip.split("."))
    assert all(len(r.payload) == 512 and r.udp_length == 520 for r in data)


def test_reachability_bound_matches_shortest_paths() -> None:
    rng = np.random.default_rng(5)
    for _ in range(30):
        pos = rng.uniform(0, 1000, size=(40, 2))
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        hops = shortest_path(np.where(d <= 250.0, 1.0, 0.0), unweighted=True, directed=False)
        src = int(rng.integers(40))
        expected = np.isfinite(hops[src])
        np.testing.assert_array_equal(reachable_set(pos, 250.0, src), expected)
        labels = component_labels(pos, 250.0)
        np.testing.assert_array_equal(labels == labels[src], expected)


def test_reachability_follows_a_node_that_walks_away() -> None:
    # 0 - 1 - 2 on a line, 200 m apart; node 2 walks away at 10 m/s from t = 0
    def positions_at(t):
        return np.array([[0.0, 0.0], [200.0, 0.0], [400.0 + 10.0 * t, 0.0]])

    times = np.array([0.0, 4.9, 5.0, 5.1, 9.0])
    got = reachability(positions_at, times, np.zeros(5, int), np.full(5, 2), 250.0)
    assert got.tolist() == [True, True, True, False, False]


class CountingService(NodeService):
    name = "counting"
    period_s = 0.5
    start_s = 0.25

    def __init__(self) -> None:
        self.calls: list[float] = []

    def step(self, now_s, positions_m, velocities_mps):
        self.calls.append(now_s)
        return [
            (i, LocationEstimate((float(x), 0.0, 0.0, float(y), 0.0, 0.0), ()))
            for i, (x, y) in enumerate(positions_m)
        ]

    def metrics(self, routers):
        return {"calls": len(self.calls), "seen": sum(r.stats["locations"] for r in routers)}


def test_services_are_called_periodically_and_their_events_reach_routers() -> None:
    service = CountingService()
    cfg = config_from_dict({"nodes": 3, "duration_s": 5.0, "traffic": {"pairs": 0}})
    res = simulate(
        cfg, mobility=chain(3, 100.0, 5.0), router_factory=beacon_factory({}, 0), services=[service]
    )
    assert service.calls == pytest.approx([0.25 + 0.5 * k for k in range(10)])
    assert res.metrics["services"]["counting"] == {"calls": 10, "seen": 30}


def test_trace_out_replays_the_same_motion(tmp_path) -> None:
    trace = tmp_path / "motion.ns2"
    cfg = config_from_dict(
        {
            "nodes": 10,
            "duration_s": 30.0,
            "traffic": {"pairs": 1},
            "outputs": {"trace_out": str(trace)},
        }
    )
    first = simulate(cfg, router_factory=oracle_factory(10))
    replay_cfg = config_from_dict(
        {
            "nodes": 10,
            "duration_s": 30.0,
            "traffic": {"pairs": 1},
            "mobility": {"model": "trace", "params": {"path": str(trace)}},
        }
    )
    second = simulate(replay_cfg, router_factory=oracle_factory(10))
    for t in np.linspace(0, 30, 61):
        np.testing.assert_allclose(
            second.topology.positions(t), first.topology.positions(t), atol=1e-6
        )
    assert read_setdest(trace, n_nodes=10).n_nodes == 10
    # same seed, same positions (to 1e-9 m): same traffic pairs and same outcome
    assert second.metrics["sent"] == first.metrics["sent"]
    assert second.metrics["received"] == first.metrics["received"]


@settings(max_examples=15, deadline=None)
@given(st.integers(min_value=0, max_value=10_000))
def test_rician_runs_deliver_only_over_received_hops(seed: int) -> None:
    cfg = config_from_dict(
        {
            "nodes": 4,
            "duration_s": 3.0,
            "seed": seed,
            "channel": {"model": "rician", "k_factor": 2.0},
            "traffic": {"flows": [{"src": 0, "dst": 3}], "start_s": 0.0, "rate_pps": 20.0},
        }
    )
    res = simulate(
        cfg, mobility=chain(4, 230.0, 3.0), router_factory=beacon_factory(chain_routes(4))
    )
    m = res.metrics
    assert m["received"] + sum(m["drops"].values()) + m["pending_at_end"] == m["sent"]
    for uid in res.delivered_uids:
        assert [h[1:] for h in res.paths[uid]] == [(0, 1), (1, 2), (2, 3)]


def test_services_named_in_the_config_come_from_the_registry() -> None:
    from ugvnet.errors import InputError
    from ugvnet.netsim import services

    made: list[dict] = []

    def factory(params, context):
        made.append({"params": params, "nodes": context.n_nodes})
        service = CountingService()
        service.period_s = params["period_s"]
        return service

    services.register("test-counting", factory)
    cfg = config_from_dict(
        {
            "nodes": 3,
            "duration_s": 2.0,
            "traffic": {"pairs": 0},
            "services": [{"name": "test-counting", "params": {"period_s": 1.0}}],
        }
    )
    res = simulate(cfg, mobility=chain(3, 100.0, 2.0), router_factory=beacon_factory({}, 0))
    assert made == [{"params": {"period_s": 1.0}, "nodes": 3}]
    assert res.metrics["services"]["counting"]["calls"] == 2  # t = 0.25 and 1.25 s
    with pytest.raises(InputError, match="services.0.name"):  # refused at the edge
        config_from_dict({"nodes": 3, "services": [{"name": "no-such-service"}]})
