"""``benchmarks/validate_ns3.py --replicates K``: each trace and flow replayed K times on
each side with other random draws, and each simulator compared with itself
(docs/ns3-validation.md, "Each simulator against itself")."""

import argparse
import math

import pytest

KEYS = ("pdr", "rreq", "rrep", "rerr", "hello", "sent", "received")


def _args(**over) -> argparse.Namespace:
    base = dict(
        mac="csma",
        collisions=False,
        jitter_step_s=0.0,
        propagation_delay="off",
        preamble_window_s=0.0,
        ns3_queue="off",
        ns3_access="off",
        duration=20.0,
        range=250.0,
        pairs=2,
        aodv_param={},
        fates=None,
    )
    return argparse.Namespace(**(base | over))


def test_replicate_zero_replayed_from_the_trace_is_the_run_itself(v, tmp_path) -> None:
    # The replicate reads the motion back from the setdest trace written for ns-3 and takes
    # the flows explicitly: with the run's own seed it must be the same run, so that a
    # replicate differs from its run only by the random draws of the link layer and routers.
    base = v.run_ugvnet(_args(), 40, 3, tmp_path)
    again = v.run_ugvnet_replicate(_args(), base, 0)
    assert base["metrics"]["sent"] > 0 and base["metrics"]["received"] > 0
    assert {k: again[k] for k in KEYS} == {k: base["metrics"][k] for k in KEYS}
    other = v.run_ugvnet_replicate(_args(), base, 1)
    assert other["sent"] == base["metrics"]["sent"]  # the same flows and generation instants
    assert {k: other[k] for k in KEYS} != {k: base["metrics"][k] for k in KEYS}


def test_an_ns3_replicate_changes_only_the_run_number(v) -> None:
    spec = {
        "nodes": 3,
        "seed": 7,
        "trace": "t.ns_movements",
        "range_m": 250.0,
        "duration_s": 10.0,
        "arp": "static",
        "size_bytes": 512,
        "port": 9,
        "aodv": {},
        "flows": [[0, 1]],
        "gen_time_s": [1.0],
        "gen_flow": [0],
        "sample_time_s": [0.0],
    }
    plain = v._spec_text(spec).splitlines()
    second = v._spec_text(spec | {"replicate": 2}).splitlines()
    assert "run 7" in plain
    assert f"run {7 + 2 * v.REPLICATE_SEED_STRIDE}" in second
    assert [a for a, b in zip(plain, second, strict=True) if a != b] == ["run 7"]


def _run(nodes, seed, ugvnet_pdrs, ns3_pdrs, counts=(100, 100)):
    def metrics(pdr, count):
        return {
            "pdr": pdr,
            "delay_ms_mean": 10.0,
            "delay_ms_p50": 5.0,
            **dict.fromkeys(("rreq", "rrep", "rerr", "hello"), count),
        }

    return {
        "nodes": nodes,
        "seed": seed,
        "ugvnet": metrics(ugvnet_pdrs[0], counts[0]),
        "ugvnet_replicates": [metrics(p, counts[0]) for p in ugvnet_pdrs[1:]],
        "ns3_static": metrics(ns3_pdrs[0], counts[1]),
        "ns3_static_replicates": [metrics(p, counts[1]) for p in ns3_pdrs[1:]],
    }


def test_summary_of_replicates_by_hand(v) -> None:
    runs = [
        _run(50, 1, (0.60, 0.50), (0.40, 0.50), counts=(120, 100)),
        _run(50, 2, (0.70, 0.70), (0.60, 0.80), counts=(120, 100)),
    ]
    (row,) = v.summarize_replicates(runs, "static")
    # single runs: gaps 0.20 and 0.10 -> mean 0.15, SD 0.0707, SE 0.05
    assert row["gap_single"] == pytest.approx((0.15, 0.05))
    # ns-3 against itself: +0.10 and +0.20 -> 0.15 (SE 0.05); ugvnet: -0.10 and 0 -> -0.05
    assert row["ns3_self"] == pytest.approx((0.15, 0.05))
    assert row["ugvnet_self"] == pytest.approx((-0.05, 0.05))
    # replicate means: 0.55 - 0.45 and 0.70 - 0.70 -> 0.05 (SE 0.05)
    assert row["gap_means"] == pytest.approx((0.05, 0.05))
    # spread over a trace's replicates: variances 0.005, 0.02 (ns-3), 0.005, 0 (ugvnet)
    assert row["ns3_sd"] == pytest.approx(math.sqrt(0.0125))
    assert row["ugvnet_sd"] == pytest.approx(math.sqrt(0.0025))
    assert row["rreq"] == pytest.approx(0.2) and row["rreq_ns3_self"] == pytest.approx(0.0)
    assert row["replicates"] == 2 and row["seeds"] == 2


def test_replicates_are_bounded_and_exclude_fates(v, capsys) -> None:
    for argv in (
        ["--replicates", "0"],
        ["--replicates", "11"],
        ["--replicates", "2", "--fates", "d"],
    ):
        with pytest.raises(SystemExit) as exit_info:
            v.main(argv)
        assert exit_info.value.code == 2
        assert "--replicates" in capsys.readouterr().err
