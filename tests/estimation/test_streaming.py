"""The chunked ``summary`` study against the full-storage one, and its pieces."""

from __future__ import annotations

import numpy as np
import pytest

from ugvnet import budget
from ugvnet.errors import InputError
from ugvnet.estimation import indices as ix
from ugvnet.estimation.config import TrackingConfig, load_tracking_config
from ugvnet.estimation.streaming import IndexAccumulator
from ugvnet.estimation.study import (
    build_models,
    json_ready,
    run_tracking_study,
    simulate_chunks,
    simulate_truth,
)

#: Wall-clock numbers: the only summary entries that differ from run to run.
TIMING_KEYS = ("elapsed_s", "cost_per_step_us")


def assert_same_summary(a, b, rtol: float, path: str = "") -> None:
    """Every key equal; floats to ``rtol`` relative; booleans, counts and text exactly."""
    if isinstance(a, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        for key in a:
            if key not in TIMING_KEYS:
                assert_same_summary(a[key], b[key], rtol, f"{path}.{key}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_summary(x, y, rtol, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert abs(a - b) <= rtol * max(abs(a), abs(b)), (path, a, b)
    else:
        assert a == b, (path, a, b)


def _summary(cfg: TrackingConfig, **kw) -> dict:
    return json_ready(run_tracking_study(cfg, **kw).summary)


def test_summary_mode_equals_full_storage_on_200_paper_realizations() -> None:
    # §5.1 defaults: the paper preset, 300 s = 600 steps, the EKF.
    cfg = load_tracking_config(None, preset="paper", runs=200)
    assert cfg.steps == 600 and cfg.estimators == ["ekf"]
    full = run_tracking_study(cfg)
    summary = run_tracking_study(cfg, store="summary", chunk=64)
    assert_same_summary(json_ready(full.summary), json_ready(summary.summary), 1e-9)
    # The realization the single-track figures show is kept whole.
    for field in ("x_prior", "P_prior", "x_post", "innovations", "S"):
        np.testing.assert_allclose(
            getattr(summary.outcomes["ekf"].result, field)[0],
            getattr(full.outcomes["ekf"].result, field)[0],
            rtol=1e-12,
            atol=1e-9,
        )
    np.testing.assert_array_equal(summary.truth[0], full.truth[0])
    assert summary.truth.shape[0] == 1 and summary.runs == 200
    # the per-step curves behind the figures
    o_full, o_sum = full.outcomes["ekf"], summary.outcomes["ekf"]
    np.testing.assert_allclose(o_sum.position_rmse, o_full.position_rmse, rtol=1e-9)
    np.testing.assert_allclose(o_sum.nees.values, o_full.nees.values, rtol=1e-9)
    np.testing.assert_allclose(
        o_sum.whiteness.autocorrelation, o_full.whiteness.autocorrelation, rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(o_sum.wssr.wssr, o_full.wssr.wssr, rtol=1e-9)
    np.testing.assert_allclose(summary.bound.std(), full.bound.std(), rtol=1e-9)
    sd = full.bound.std()  # off-diagonal entries relative to sqrt(P_ii P_jj)
    scale = sd[:, :, None] * sd[:, None, :]
    np.testing.assert_allclose(summary.bound.filtered / scale, full.bound.filtered / scale,
                               atol=1e-9)  # fmt: skip


#: Random truth with random commands, missed measurements, three estimators and the
#: distance breakdown: every branch of the chunked simulation and accumulation.
RANDOM = dict(
    runs=24,
    duration_s=40.0,
    transient_s=10.0,
    wssr_window=5,
    p_miss=0.15,
    command_process="random",
    command="unknown",
    estimators=["ekf", "ukf", "imm"],
)


def test_summary_mode_equals_full_storage_on_random_truth_with_misses() -> None:
    cfg = load_tracking_config(None, preset="random-truth", **RANDOM)
    full = _summary(cfg)
    assert full["truth_varies"] and "distance_breakdown" in full
    assert_same_summary(full, _summary(cfg, store="summary", chunk=5), 1e-9)


def test_results_do_not_depend_on_the_chunk_size() -> None:
    cfg = load_tracking_config(None, preset="random-truth", **{**RANDOM, "estimators": ["ekf"]})
    one = _summary(cfg, store="summary", chunk=1)
    for chunk in (7, 24, 1000):
        assert_same_summary(one, _summary(cfg, store="summary", chunk=chunk), 1e-12)


@pytest.mark.parametrize(
    "fields",
    [
        dict(preset="paper", runs=11, duration_s=20.0),
        dict(preset="random-truth", runs=11, duration_s=20.0, p_miss=0.3),
        dict(preset="random-truth", runs=11, duration_s=20.0, command_process="random"),
    ],
)
def test_chunked_simulation_makes_the_draws_of_one_batch(fields) -> None:
    cfg = load_tracking_config(None, **fields)
    truth_model, _, sensor = build_models(cfg)
    truth, commands, z = simulate_truth(cfg, truth_model, sensor)
    parts = list(simulate_chunks(cfg, truth_model, sensor, 4))
    assert [p.rows for p in parts] == [slice(0, 4), slice(4, 8), slice(8, 11)]
    np.testing.assert_allclose(np.concatenate([p.truth for p in parts]), truth, rtol=1e-13)
    np.testing.assert_array_equal(np.concatenate([p.commands for p in parts]), commands)
    chunked_z = np.concatenate([p.measurements for p in parts])
    np.testing.assert_array_equal(np.isnan(chunked_z), np.isnan(z))
    np.testing.assert_allclose(chunked_z, z, rtol=1e-13)
    if cfg.p_miss > 0:
        assert np.isnan(z).mean() == pytest.approx(cfg.p_miss, abs=0.03)


def test_particle_filters_are_refused_in_summary_mode() -> None:
    cfg = TrackingConfig(runs=2, duration_s=20.0, transient_s=5.0, wssr_window=5,
                         estimators=["ekf", "pf"])  # fmt: skip
    with pytest.raises(InputError) as info:
        run_tracking_study(cfg, store="summary")
    assert info.value.field == "store" and "pf" in str(info.value)
    for bad in ({"store": "everything"}, {"store": "summary", "chunk": 0}):
        with pytest.raises(InputError):
            run_tracking_study(cfg, **bad)


def test_pooled_zero_mean_merges_chunks_like_one_sample() -> None:
    # Independent reference: numpy's nanmean / nanvar of all samples of a station at once.
    rng = np.random.default_rng(7)
    R, K, m = 9, 30, 3
    e = rng.normal(2.0, 3.0, (R, K, m))
    e[rng.random(e.shape) < 0.2] = np.nan
    e[:4, :, 1] = np.nan  # station 2 missed throughout the first chunk
    innov = e.copy()
    S = np.broadcast_to(np.eye(m), (R, K, m, m)).copy()
    acc = IndexAccumulator(R, K, m, 0, 3, 0.95, 0.99, 0.1)
    truth = np.zeros((R, K + 1, 6))
    for rows in (slice(0, 4), slice(4, 5), slice(5, 9)):
        c = rows.stop - rows.start
        result = ix_result(c, K, m, innov[rows], S[rows])
        acc.add(truth[rows], result)
    zm = acc.result().zero_mean
    flat = e.transpose(2, 0, 1).reshape(m, -1)
    np.testing.assert_allclose(zm.statistic, np.nanmean(flat, axis=1), rtol=1e-12)
    n = np.isfinite(flat).sum(axis=1)
    np.testing.assert_array_equal(zm.samples, n)
    bound = 1.959963984540054 * np.sqrt(np.nanvar(flat, axis=1) / n)
    np.testing.assert_allclose(zm.bound, bound, rtol=1e-12)


def ix_result(c: int, K: int, m: int, innov: np.ndarray, S: np.ndarray):
    """A FilterResult of ``c`` realizations with the given innovations and S (the state
    outputs are zero with unit covariances)."""
    from ugvnet.estimation.base import FilterResult

    P = np.broadcast_to(np.eye(6), (c, K, 6, 6)).copy()
    x = np.zeros((c, K, 6))
    return FilterResult(x, P, x, P, innov, S, np.zeros((c, 6)), np.eye(6))


def test_whiteness_from_chunk_sums_equals_the_direct_test() -> None:
    rng = np.random.default_rng(3)
    e = np.cumsum(rng.standard_normal((6, 50, 2)), axis=1)  # coloured
    e[rng.random(e.shape) < 0.1] = np.nan
    direct = ix.whiteness_test(e)
    pooled = np.zeros((50, 2))
    count = np.zeros(2, dtype=int)
    outside = []
    for rows in (slice(0, 1), slice(1, 6)):
        sums, n_r = ix.autocovariance_sums(e[rows])
        pooled += sums.sum(axis=0)
        count += n_r.sum(axis=0)
        outside.append(ix.lags_outside(sums, n_r, 0.95))
    merged = ix.whiteness_from_sums(pooled, count, np.concatenate(outside), 0.95, 0.05)
    np.testing.assert_allclose(merged.autocorrelation, direct.autocorrelation, rtol=1e-12)
    np.testing.assert_array_equal(merged.realization_passed, direct.realization_passed)
    assert not direct.passed.any()  # a random walk is not white


def test_budget_knows_summary_mode_memory() -> None:
    cfg = load_tracking_config(None, preset="paper", runs=10_000)
    full = budget.tracking_estimate(cfg)
    summary = budget.tracking_estimate(cfg, store="summary", chunk=250)
    assert full.memory_bytes > 6e9  # every covariance of 10 000 realizations
    assert summary.memory_bytes < 1e9
    assert summary.events == full.events
    assert budget.check(summary, "track") is summary
