"""The default run function against the real simulator (tiny sizes)."""

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.experiments import netsim_run
from ugvnet.experiments.backends import reproducible_metrics
from ugvnet.experiments.config import build_campaign
from ugvnet.experiments.expand import expand
from ugvnet.routing import registry

PAPER_PROTOCOLS = ["aodv", "locpred", "locpred-let"]


def small(protocols=PAPER_PROTOCOLS, **overrides):
    data = {
        "seed": 4,
        "duration_s": 12.0,
        "area": {"width_m": 800.0, "height_m": 600.0},
        "channel": {"model": "rician", "range_m": 400.0},
        "sweep": {"nodes": [8], "protocol.name": protocols, "distributions": 2, "pairs": 2},
    }
    data.update(overrides)
    return build_campaign(data)


def test_run_spec_maps_onto_the_simulator_configuration() -> None:
    run = expand(small())[0]
    cfg = netsim_run.simulation_config(run)
    assert cfg.nodes == 8 and cfg.duration_s == 12.0 and cfg.seed == run.seeds.simulation
    assert (cfg.area.width_m, cfg.area.height_m) == (800.0, 600.0)
    assert cfg.channel.model == "rician" and cfg.channel.range_m == 400.0
    assert [(f.src, f.dst) for f in cfg.traffic.flows] == [(run.source, run.destination)]
    assert (cfg.traffic.rate_pps, cfg.traffic.size_bytes) == (4.0, 512)
    assert cfg.protocol.name == run.protocol
    assert cfg.link.mac == "ideal" and not cfg.link.collisions


def test_campaign_can_ask_for_carrier_sense() -> None:
    run = expand(small(link={"collisions": True, "mac": "csma"}))[0]
    cfg = netsim_run.simulation_config(run)
    assert cfg.link.mac == "csma" and cfg.link.collisions
    assert run.run_id != expand(small())[0].run_id


def test_campaign_can_ask_for_dcf_and_still_accepts_none() -> None:
    cfg = netsim_run.simulation_config(expand(small(link={"mac": "dcf"}))[0])
    assert cfg.link.mac == "dcf"
    assert netsim_run.simulation_config(expand(small(link={"mac": "none"}))[0]).link.mac == "ideal"
    with pytest.raises(InputError):
        expand(small(link={"mac": "aloha"}))


def test_protocols_and_pairs_of_a_distribution_share_the_mobility_trace() -> None:
    runs = [r for r in expand(small()) if (r.n_nodes, r.distribution) == (8, 1)]
    assert len(runs) == 2 * 3
    times = np.linspace(0.0, 12.0, 7)
    traces = [
        np.stack([m.positions(t) for t in times])
        for m in (netsim_run.build_run_mobility(r, None) for r in runs)
    ]
    for trace in traces[1:]:
        np.testing.assert_array_equal(trace, traces[0])
    other = next(r for r in expand(small()) if r.distribution == 0)
    assert not np.array_equal(
        netsim_run.build_run_mobility(other, None).positions(6.0), traces[0][3]
    )


def test_pinned_nodes_stay_put() -> None:
    campaign = small(mode="paper")
    run = next(
        r
        for r in expand(campaign, source_position=lambda c: (100.0, 200.0))
        if r.protocol == "locpred"
    )
    mob = netsim_run.build_run_mobility(run, None)
    for t in (0.0, 5.0, 11.0):
        assert tuple(mob.positions(t)[run.source]) == (100.0, 200.0)
        dst = run.pinned[1]
        assert tuple(mob.positions(t)[run.destination]) == (dst.x_m, dst.y_m)


@pytest.mark.parametrize("protocol", ["aodv", "locpred", "locpred-let"])
def test_real_run_is_deterministic_and_reports_the_paper_metrics(protocol) -> None:
    run = next(r for r in expand(small(protocols=[protocol])))
    a, b = (reproducible_metrics(netsim_run.run(run)) for _ in range(2))
    assert a == b
    for key in ("pdr", "delay_ms_mean_excl_discovery", "sent", "received", "reachable_frac"):
        assert key in a
    assert a["sent"] == 4 * 11 and 0.0 <= a["pdr"] <= 1.0
    assert a["received"] == round(a["pdr"] * a["sent"])


def test_real_campaign_is_identical_serial_and_in_a_process_pool(tmp_path) -> None:
    import json

    from ugvnet.experiments.backends import ProcessPoolBackend, SerialBackend
    from ugvnet.experiments.runner import run_campaign
    from ugvnet.experiments.store import ResultStore

    protocols = [p for p in ("aodv", "locpred") if p in registry.available()]
    campaign = small(protocols=protocols, duration_s=4.0)
    run_campaign(campaign, tmp_path / "serial", SerialBackend())
    run_campaign(campaign, tmp_path / "pool", ProcessPoolBackend(2))

    def content(folder):
        with ResultStore.open_existing(folder) as store:
            return [(r.run_id, r.status, json.dumps(r.metrics, sort_keys=True)) for r in store]

    serial = content(tmp_path / "serial")
    assert len(serial) == 4 * len(protocols) and all(s == "ok" for _, s, _ in serial)
    assert content(tmp_path / "pool") == serial
