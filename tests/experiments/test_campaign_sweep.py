"""One schema: sweep axes over any setting of the simulate configuration, old campaign keys,
and the shipped presets unchanged by the new schema."""

import hashlib
import itertools
import json
import warnings
from pathlib import Path

import pytest

from ugvnet.errors import DeprecatedKeyWarning
from ugvnet.experiments.backends import reproducible_metrics
from ugvnet.experiments.config import load_campaign
from ugvnet.experiments.expand import expand
from ugvnet.experiments.netsim_run import run as netsim_run
from ugvnet.experiments.runner import run_campaign
from ugvnet.experiments.store import ResultStore

HERE = Path(__file__).parent
K_SIGMAS = (0.0, 1.0, 3.0)
RANGES_M = (150.0, 300.0)

SWEEP = """
name = "k-sigma-range"
seed = 3
nodes = 10
duration_s = 10.0
simulator = "router_probe:run"

[area]
width_m = 600.0
height_m = 600.0

[protocol]
name = "locpred-let"

[sweep]
"protocol.params.k_sigma" = [0.0, 1.0, 3.0]
channel.range_m = [150.0, 300.0]
distributions = 1
pairs = 1
"""


def test_a_campaign_sweeps_k_sigma_and_range_and_locpred_let_predicts_with_them(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.syspath_prepend(str(HERE))  # router_probe.py: reports what the routers hold
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    campaign = load_campaign(path)
    runs = expand(campaign)
    wanted = set(itertools.product(K_SIGMAS, RANGES_M))
    assert len(runs) == 6
    cells = {(r.config.protocol.params["k_sigma"], r.config.channel.range_m) for r in runs}
    assert cells == wanted
    assert {r.protocol for r in runs} == {"locpred-let"}
    # paired: every cell runs on the same motion, pair and simulation seed
    assert len({(r.seeds, r.source, r.destination) for r in runs}) == 1

    outcome = run_campaign(campaign, tmp_path / "out")
    assert (outcome.executed, outcome.failed) == (6, 0)
    with ResultStore.open_existing(tmp_path / "out") as store:
        records = store.records()
    mean_life = {}
    for rec in records:
        axes = rec.config["axes"]
        k_sigma, range_m = axes["protocol.params.k_sigma"], axes["channel.range_m"]
        probe = rec.metrics["probe"]
        # what every router of the run was built with: the swept values, not the defaults
        # (k_sigma 0.5, range 250 m)
        assert probe["range_m"] == [range_m] and probe["k_sigma"] == [k_sigma]
        assert probe["lifetimes_s"], "locpred-let made no prediction"
        mean_life[(k_sigma, range_m)] = sum(probe["lifetimes_s"]) / len(probe["lifetimes_s"])
    assert set(mean_life) == wanted
    # The predictions follow the swept values: the effective range R - k_sigma sigma_p
    # shrinks with k_sigma (shorter predicted lifetimes) and grows with R (longer ones).
    for range_m in RANGES_M:
        lives = [mean_life[(k, range_m)] for k in K_SIGMAS]
        assert lives == sorted(lives, reverse=True) and lives[0] > lives[-1]
    for k_sigma in K_SIGMAS:
        assert mean_life[(k_sigma, 300.0)] > mean_life[(k_sigma, 150.0)]


@pytest.mark.parametrize("preset", ["quick", "paper-literal"])
def test_an_old_key_file_loads_with_one_note_per_key_and_expands_to_the_same_runs(
    preset,
) -> None:
    old_file = HERE / "data" / f"{preset}-old-keys.toml"  # the preset as shipped before
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        old = load_campaign(old_file)
        again = load_campaign(old_file)  # a second load adds no line
    notes = [str(w.message) for w in caught if issubclass(w.category, DeprecatedKeyWarning)]
    assert len(notes) == len(set(notes)) == 10
    for old_key, new_key in [
        ("network.range_m", "channel.range_m"),
        ("network.channel", "channel.model"),
        ("network.mac", "link.mac"),
        ("network.area_m", "area.width_m"),
        ("traffic.packet_bytes", "traffic.size_bytes"),
        ("protocols", "sweep.protocol.name"),
        ("sweep.n_nodes", "sweep.nodes"),
        ("mobility.speed_mps", "mobility.params"),
    ]:
        assert sum(f"key {old_key} is" in n and new_key in n for n in notes) == 1, old_key
    new = load_campaign(preset)
    assert old == new == again
    source = {"source_position": lambda c: (700.0, 900.0)}
    assert [r.run_id for r in expand(old, **source)] == [r.run_id for r in expand(new, **source)]


def _projection(run: dict) -> dict:
    """What the campaign of the old schema set in each run (coordinates, seeds, pinned
    nodes, and the simulate settings it passed), as JSON types."""
    c = run["config"]
    return {
        "coordinates": list(run["coordinates"]),
        "seeds": run["seeds"],
        "pinned": run["pinned"],
        "nodes": c["nodes"],
        "area": [c["area"]["width_m"], c["area"]["height_m"]],
        "duration_s": c["duration_s"],
        "seed": c["seed"],
        "mobility": [c["mobility"]["model"], c["mobility"]["params"]],
        "channel": [c["channel"]["model"], c["channel"]["range_m"], c["channel"]["k_factor"]],
        "link": [c["link"]["mac"], c["link"]["collisions"]],
        "traffic": [
            c["traffic"]["flows"],
            c["traffic"]["pairs"],
            c["traffic"]["rate_pps"],
            c["traffic"]["size_bytes"],
            c["traffic"]["start_s"],
            c["traffic"]["stop_s"],
        ],
        "protocol": [c["protocol"]["name"], c["protocol"]["params"]],
        "services": c["services"],
    }


#: sha256 (first 16 hex digits) of the projections of every run of each preset, computed
#: with the code before the one schema (commit 543b1ee, its netsim_run.simulation_config).
PRESET_DIGESTS = {
    "quick": "1282da5be353095a",
    "paper": "27b7924d1833945f",
    "paper-literal": "804f935afaa1944a",
}


@pytest.mark.parametrize("preset", sorted(PRESET_DIGESTS))
def test_the_presets_expand_to_the_runs_they_had_before_the_one_schema(preset) -> None:
    rows = []
    for r in expand(load_campaign(preset)):
        dumped = r.model_dump(mode="json")
        dumped["coordinates"] = r.coordinates
        rows.append(_projection(dumped))
    digest = hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest()[:16]
    assert digest == PRESET_DIGESTS[preset]


#: (sent, received, control packets, route discoveries) of one run per preset, measured
#: with the code before the one schema (commit 543b1ee).
PRESET_RUNS = {
    ("quick", (50, 0, 0, "locpred-let")): (236, 226, 3597, 14),
    ("paper-literal", (50, 0, 0, "locpred-let")): (396, 101, 5961, 12),
}


@pytest.mark.slow
@pytest.mark.parametrize(("preset", "coordinates"), sorted(PRESET_RUNS))
def test_a_preset_run_gives_the_metrics_it_gave_before_the_one_schema(preset, coordinates) -> None:
    spec = next(r for r in expand(load_campaign(preset)) if r.coordinates == coordinates)
    m = reproducible_metrics(netsim_run(spec))
    got = (m["sent"], m["received"], m["control_packets"], m["route_discoveries"])
    assert got == PRESET_RUNS[(preset, coordinates)]


def test_the_python_api_takes_the_new_form_and_merges_tables(tmp_path) -> None:
    import ugvnet

    c = ugvnet.campaign(
        {
            "name": "api",
            "seed": 5,
            "duration_s": 10.0,
            "simulator": "ugvnet.experiments.synthetic:run",
            "protocol": {"name": "locpred-let"},
            "sweep": {"nodes": [10, 20], "distributions": 1, "pairs": 2},
        },
        out_dir=tmp_path,
        channel={"model": "rician"},
        sweep={"protocol.params.k_sigma": [1.0, 2.0, 3.0]},
    )
    assert c.config.base.channel.model == "rician" and c.config.base.channel.range_m == 250.0
    assert c.config.sizes == [10, 20] and c.outcome.total == 2 * 3 * 2
    assert c.config.series == [f"locpred-let protocol.params.k_sigma={k}" for k in (1.0, 2.0, 3.0)]
    frame = c.to_pandas()
    assert sorted(set(frame["protocol"])) == c.config.series
    assert sorted(set(frame["sweep.protocol.params.k_sigma"])) == [1.0, 2.0, 3.0]


def test_a_report_of_swept_series_without_aodv_is_written(tmp_path) -> None:
    from ugvnet.experiments.config import build_campaign
    from ugvnet.report.campaign_report import write_campaign_report

    campaign = build_campaign(
        {
            "name": "no-aodv",
            "duration_s": 10.0,
            "simulator": "ugvnet.experiments.synthetic:run",
            "protocol": {"name": "locpred-let"},
            "sweep": {"nodes": [10, 20], "channel.range_m": [200.0, 300.0], "distributions": 1},
        }
    )
    run_campaign(campaign, tmp_path)
    page = write_campaign_report(campaign, tmp_path).read_text()
    for series in campaign.series:
        assert series in page
    assert "the campaign does not run AODV and a LocPred protocol" in page
