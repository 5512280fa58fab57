import hashlib
import json

import numpy as np

from ugvnet.experiments.expand import (
    LOCPRED_PROTOCOLS,
    canonical_json,
    config_hash,
    derive_seed,
    expand,
)


def test_one_run_per_coordinate_with_unique_stable_hashes(campaign) -> None:
    runs = expand(campaign)
    assert len(runs) == 2 * 2 * 3 * 3
    assert len({r.run_id for r in runs}) == len(runs)
    assert [r.run_id for r in expand(campaign)] == [r.run_id for r in runs]
    # The hash is SHA-256 of the sorted-key JSON of the run, computed independently here.
    run = runs[5]
    payload = json.dumps(json.loads(canonical_json(run)), sort_keys=True, separators=(",", ":"))
    assert config_hash(run) == hashlib.sha256(payload.encode()).hexdigest()
    assert '"seeds"' in canonical_json(run)


def test_seeds_follow_seedsequence_on_the_coordinates(campaign) -> None:
    run = next(r for r in expand(campaign) if (r.n_nodes, r.distribution, r.pair) == (20, 1, 2))
    seq = np.random.SeedSequence(7, spawn_key=(0, 20, 1))
    assert run.seeds.mobility == int(seq.generate_state(1, np.uint64)[0] & np.uint64(2**63 - 1))
    assert run.seeds.pair == derive_seed(7, 1, 20, 1, 2)
    assert run.seeds.simulation == derive_seed(7, 2, 20, 1, 2)


def test_seeds_depend_on_coordinates_not_on_list_position(tiny_campaign) -> None:
    small = {r.coordinates: r for r in expand(tiny_campaign())}
    axes = {"nodes": [5, 10, 20, 30], "protocol.name": ["aodv", "locpred", "locpred-let"]}
    bigger = tiny_campaign(sweep={**axes, "distributions": 3, "pairs": 4})
    big = {r.coordinates: r for r in expand(bigger)}
    for coord, run in small.items():
        assert big[coord].seeds == run.seeds
        assert big[coord].run_id == run.run_id


def test_changed_parameter_changes_every_hash(campaign, tiny_campaign) -> None:
    before = {r.coordinates: r.run_id for r in expand(campaign)}
    after = {r.coordinates: r.run_id for r in expand(tiny_campaign(channel={"range_m": 200.0}))}
    assert before.keys() == after.keys()
    assert all(before[c] != after[c] for c in before)
    other_seed = {r.coordinates: r.seeds for r in expand(tiny_campaign(seed=8))}
    assert all(other_seed[r.coordinates] != r.seeds for r in expand(campaign))


def test_paired_mode_shares_mobility_pair_and_seeds_across_protocols(campaign) -> None:
    cells: dict[tuple, list] = {}
    for run in expand(campaign):
        cells.setdefault(run.coordinates[:3], []).append(run)
    for runs in cells.values():
        assert sorted(r.protocol for r in runs) == ["aodv", "locpred", "locpred-let"]
        assert len({(r.seeds, r.source, r.destination, r.pinned) for r in runs}) == 1
    # Pairs of one distribution share the spatial distribution, and differ in (s, d) seeds.
    dist = [
        r for r in expand(campaign) if (r.n_nodes, r.distribution, r.protocol) == (20, 0, "aodv")
    ]
    assert len({r.seeds.mobility for r in dist}) == 1
    assert len({r.seeds.pair for r in dist}) == len(dist)
    assert all(r.source != r.destination and r.source < 20 for r in dist)


def test_paper_mode_pins_locpred_source_at_the_ekf_estimate_and_a_uniform_destination(
    tiny_campaign,
) -> None:
    axes = {"nodes": [10], "protocol.name": ["aodv", "locpred", "locpred-let"]}
    campaign = tiny_campaign(mode="paper", sweep={**axes, "distributions": 2, "pairs": 40})
    runs = expand(campaign, source_position=lambda c: (123.0, 456.0))
    for run in runs:
        if run.protocol in LOCPRED_PROTOCOLS:
            (src, dst) = run.pinned
            assert (src.node, src.x_m, src.y_m) == (run.source, 123.0, 456.0)
            assert dst.node == run.destination
            assert 0 <= dst.x_m <= 2000 and 0 <= dst.y_m <= 1500
        else:
            assert run.pinned == ()
    dests = np.array([[r.pinned[1].x_m, r.pinned[1].y_m] for r in runs if r.protocol == "locpred"])
    # Uniform over the area: means near the centre (80 draws, loose 4-sigma bounds).
    assert abs(dests[:, 0].mean() - 1000) < 4 * 2000 / np.sqrt(12 * 80)
    assert abs(dests[:, 1].mean() - 750) < 4 * 1500 / np.sqrt(12 * 80)
    # Both LocPred variants see the same pinned destination in a cell.
    by_cell = {}
    for r in runs:
        if r.protocol in LOCPRED_PROTOCOLS:
            by_cell.setdefault(r.coordinates[:3], set()).add(r.pinned)
    assert all(len(v) == 1 for v in by_cell.values())
