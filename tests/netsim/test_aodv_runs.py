"""Simulation acceptance tests with the real AODV router from the protocol registry."""

import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ugvnet.mobility.base import SampledMobility
from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.aodv.messages import decode

from .paths import assert_paths_valid
from .pcapread import read_pcap, tshark_count

VOLATILE = ("wall_s", "events_per_s")


@pytest.mark.parametrize("k", [2, 4, 6])
def test_static_chain_delivers_everything_over_k_minus_1_hops(k: int) -> None:
    cfg = config_from_dict(
        {"nodes": k, "duration_s": 12.0, "traffic": {"flows": [{"src": 0, "dst": k - 1}]}}
    )
    mob = StaticMobility(np.column_stack([np.arange(k) * 200.0, np.zeros(k)]), 12.0)
    res = simulate(cfg, mobility=mob)
    m = res.metrics
    assert m["sent"] == 44 and m["pdr"] == 1.0
    assert m["hops_histogram"] == {str(k - 1): 44}
    assert m["route_discoveries"] == 1
    # the paper's delay excludes discovery: only the first packet waited for a route, so
    # its delay from generation includes one RREQ/RREP round trip (> 1 ms per hop each way)
    assert m["delay_ms_mean_excl_discovery"] < m["delay_ms_mean"]
    assert m["delay_ms_max"] - m["delay_ms_max_excl_discovery"] > 2 * (k - 1) * 0.6
    assert m["delay_ms_p50"] == pytest.approx(m["delay_ms_p50_excl_discovery"])
    assert_paths_valid(res, lambda t: mob.positions(t), tolerance_m=1e-9)


def relay_scenario() -> SampledMobility:
    """0 and 2 are 400 m apart; relay 1 leaves northwards from t = 10 s (out of range of
    both at t = 15 s) while relay 3 arrives from the south by t = 8 s."""
    times = np.array([0.0, 5.0, 8.0, 10.0, 30.0])
    pos = np.zeros((5, 4, 2))
    pos[:, 0] = (0.0, 0.0)
    pos[:, 2] = (400.0, 0.0)
    pos[:, 1] = [(200.0, 0.0)] * 4 + [(200.0, 600.0)]
    pos[:, 3] = [(200.0, -600.0), (200.0, -600.0)] + [(200.0, -100.0)] * 3
    return SampledMobility(times, pos)


def test_relay_leaving_triggers_rerr_and_rediscovery_then_traffic_resumes(tmp_path) -> None:
    cfg = config_from_dict(
        {
            "nodes": 4,
            "duration_s": 30.0,
            "traffic": {"flows": [{"src": 0, "dst": 2}]},
            "outputs": {"pcap": str(tmp_path / "relay.pcap")},
        }
    )
    mob = relay_scenario()
    res = simulate(cfg, mobility=mob)
    created = {g[0]: g[4] for g in res.generated}
    before = [u for u in res.delivered_uids if created[u] < 10.0]
    after = [u for u in res.delivered_uids if created[u] > 17.0]
    assert before and all([h[2] for h in res.paths[u]] == [1, 2] for u in before)
    assert len(after) >= 0.9 * sum(1 for t in created.values() if t > 17.0)
    assert all([h[2] for h in res.paths[u]] == [3, 2] for u in after)
    assert res.metrics["route_discoveries"] >= 2
    _, records = read_pcap(tmp_path / "relay.pcap")
    rerr = [r for r in records if r.dport == 654 and r.payload[0] == 3]
    assert rerr and all(r.t_s > 15.0 for r in rerr)
    assert any(1 for r in rerr if decode(r.payload).__class__.__name__ == "Rerr")
    assert_paths_valid(res, mob.positions, tolerance_m=1e-9)


@settings(max_examples=12, deadline=None)
@given(
    n=st.integers(min_value=4, max_value=12),
    seed=st.integers(min_value=0, max_value=2**16),
)
def test_random_static_topologies_never_loop_and_use_only_links(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 700.0, size=(n, 2))
    cfg = config_from_dict(
        {
            "nodes": n,
            "duration_s": 6.0,
            "seed": seed,
            "traffic": {"pairs": 3, "start_s": 0.5, "rate_pps": 8.0},
        }
    )
    mob = StaticMobility(pos, 6.0)
    res = simulate(cfg, mobility=mob)
    assert_paths_valid(res, lambda t: pos, tolerance_m=1e-9)
    m = res.metrics
    assert m["link"]["duplicate_deliveries"] == 0 and m["link"]["misdeliveries"] == 0
    assert m["received"] <= round(m["reachable_frac"] * m["sent"])


def test_same_seed_gives_identical_aodv_metrics_and_pcap(tmp_path) -> None:
    def run(name):
        cfg = config_from_dict(
            {
                "nodes": 30,
                "duration_s": 30.0,
                "seed": 9,
                "traffic": {"pairs": 2},
                "outputs": {"pcap": str(tmp_path / f"{name}.pcap")},
            }
        )
        return simulate(cfg).metrics

    a, b = run("a"), run("b")
    for key in VOLATILE:
        a.pop(key), b.pop(key)
    assert a == b
    assert (tmp_path / "a.pcap").read_bytes() == (tmp_path / "b.pcap").read_bytes()
    # the capture carries the routers' bytes unchanged: every AODV payload decodes
    _, records = read_pcap(tmp_path / "a.pcap")
    control = [r for r in records if r.dport == 654]
    assert len(control) == a["control_packets"]
    assert {type(decode(r.payload)).__name__ for r in control} >= {"Rreq", "Rrep"}


@pytest.mark.skipif(shutil.which("tshark") is None, reason="tshark not installed")
def test_tshark_dissects_a_50_node_rwp_run_without_malformed_packets(tmp_path) -> None:
    pcap = tmp_path / "rwp50.pcap"
    cfg = config_from_dict(
        {"nodes": 50, "duration_s": 100.0, "seed": 1, "outputs": {"pcap": str(pcap)}}
    )
    m = simulate(cfg).metrics
    assert m["control_packets"] > 100

    def count(display_filter: str) -> int:
        return tshark_count(pcap, display_filter, check_ip_checksums=True)

    assert count("_ws.malformed || _ws.expert.severity >= error") == 0
    assert count("aodv") == m["control_packets"]
    total = count("frame")
    assert count("ip.checksum.status == 1") == total  # 1 = good (checking switched on)
    assert count("udp.port == 9") == m["data_transmissions"]
