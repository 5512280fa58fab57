"""The batched on-board localization service."""

from __future__ import annotations

import numpy as np
import pytest

from ugvnet.config_io import build_model
from ugvnet.errors import InputError
from ugvnet.estimation.ekf import GaussianState
from ugvnet.netsim.localization import (
    BatchedLocalizer,
    LocalizationParams,
    estimate_events,
    lifetime_errors,
    true_states,
)


def test_default_grid_covers_area_with_cell_centres():
    loc = BatchedLocalizer(LocalizationParams(), 3, 2000, 1500, np.random.default_rng(0))
    st = loc.sensor.stations_m
    assert st.shape == (12, 2)
    np.testing.assert_allclose(np.unique(st[:, 0]), [250, 750, 1250, 1750])
    np.testing.assert_allclose(np.unique(st[:, 1]), [250, 750, 1250])


def test_custom_layout_and_bad_params():
    params = LocalizationParams(layout="custom", stations_m=[(0, 0), (100, 0), (0, 100)])
    loc = BatchedLocalizer(params, 2, 2000, 1500, np.random.default_rng(0))
    assert loc.sensor.dim == 3
    with pytest.raises(InputError, match="stations_m"):
        BatchedLocalizer(
            LocalizationParams(layout="custom"), 2, 2000, 1500, np.random.default_rng(0)
        )
    with pytest.raises(InputError, match="period_s"):
        build_model(LocalizationParams, {"period_s": 0}, prefix="services.localization")


def _truth(n: int, t: float, rng_seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(rng_seed)
    p0 = rng.uniform([0, 0], [2000, 1500], size=(n, 2))
    v = rng.uniform(-10, 10, size=(n, 2))
    return true_states(p0 + v * t, v)


def test_exact_mode_returns_truth():
    loc = BatchedLocalizer(LocalizationParams(exact=True), 5, 2000, 1500, np.random.default_rng(1))
    for k in range(3):
        s = loc.step(_truth(5, 0.5 * k))
        np.testing.assert_array_equal(s.x, _truth(5, 0.5 * k))
        assert not s.P.any()


def test_filter_converges_for_all_nodes_at_once():
    n, steps, T = 40, 120, 0.5
    # Constant-velocity truth: the paper's small process noise fits it.
    params = LocalizationParams(init_sigma_pos_m=200.0, sigma_w_mps2=0.5)
    loc = BatchedLocalizer(params, n, 2000, 1500, np.random.default_rng(2))
    err0 = None
    for k in range(steps):
        truth = _truth(n, k * T)
        s = loc.step(truth)
        if k == 0:
            err0 = np.hypot(s.x[:, 0] - truth[:, 0], s.x[:, 3] - truth[:, 3])
    err = np.hypot(s.x[:, 0] - truth[:, 0], s.x[:, 3] - truth[:, 3])
    # Initial errors ~ N(0, 200 m) per axis; after 60 s of RSSI from 12 stations the median
    # error is a fraction of it and no larger than the filter's own covariance claims.
    sd = np.sqrt(s.P[:, 0, 0] + s.P[:, 3, 3])
    assert np.median(err) < 0.3 * np.median(err0)
    assert np.median(err) < 1.5 * np.median(sd)
    vel_err = np.hypot(s.x[:, 1] - truth[:, 1], s.x[:, 4] - truth[:, 4])
    assert np.median(vel_err) < 10.0  # started at ~14 m/s median error


def test_same_seed_same_estimates_and_events_shape():
    def run(seed):
        loc = BatchedLocalizer(LocalizationParams(), 6, 2000, 1500, np.random.default_rng(seed))
        for k in range(5):
            s = loc.step(_truth(6, 0.5 * k))
        return s

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)
    ev = estimate_events(a)
    assert len(ev) == 6 and len(ev[0].state) == 6 and len(ev[0].cov) == 6
    assert ev[2].state[0] == pytest.approx(a.x[2, 0])


@pytest.mark.parametrize("layout", ["float64", "float32", "transposed"])
def test_estimate_events_carry_each_nodes_rows_exactly(layout):
    """Node i's event holds row i of the means and the rows of covariance i, as Python
    floats with the arrays' values, whatever the arrays' dtype or memory layout."""
    rng = np.random.default_rng(11)
    x = rng.standard_normal((4, 6)) * 1e3
    cov = rng.standard_normal((4, 6, 6))
    if layout == "float32":
        x, cov = x.astype(np.float32), cov.astype(np.float32)
    elif layout == "transposed":  # views in another order than C's
        x = np.asfortranarray(x)
        cov = np.ascontiguousarray(cov.transpose(1, 2, 0)).transpose(2, 0, 1)
    events = estimate_events(GaussianState(x=x, P=cov))
    assert len(events) == 4
    for i, ev in enumerate(events):
        assert ev.state == tuple(float(v) for v in x[i])
        assert ev.cov == tuple(tuple(float(v) for v in row) for row in cov[i])
        assert all(type(v) is float for v in ev.state + sum(ev.cov, ()))


@pytest.mark.parametrize("name", ["ukf", "imm", "pf"])
def test_any_registered_estimator_localizes_the_nodes(name):
    """The location prediction accepts every estimator the EKF's place can take, and on the
    same measurements each converges like the EKF does."""
    n, steps, T = 12, 80, 0.5
    results = {}
    for est in ("ekf", name):
        params = LocalizationParams(
            init_sigma_pos_m=200.0, sigma_w_mps2=0.5, estimator=est, particles=2000
        )
        loc = BatchedLocalizer(params, n, 2000, 1500, np.random.default_rng(5))
        for k in range(steps):
            truth = _truth(n, k * T)
            s = loc.step(truth)
        results[est] = np.hypot(s.x[:, 0] - truth[:, 0], s.x[:, 3] - truth[:, 3])
        assert s.x.shape == (n, 6) and s.P.shape == (n, 6, 6)
    assert np.median(results[name]) < 2.0 * np.median(results["ekf"]) + 10.0


def test_unknown_estimator_is_an_input_error():
    with pytest.raises(InputError, match="estimators"):
        BatchedLocalizer(
            LocalizationParams(estimator="nope"), 2, 2000, 1500, np.random.default_rng(0)
        )


def test_the_services_estimator_takes_its_own_settings() -> None:
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import simulate

    def run(estimator_params: dict, estimator: str = "pf") -> dict:
        params = {"estimator": estimator, "particles": 200, "estimator_params": estimator_params}
        cfg = config_from_dict(
            {
                "nodes": 4,
                "duration_s": 6.0,
                "protocol": {"name": "locpred-let"},
                "services": [{"name": "localization", "params": params}],
            }
        )
        return simulate(cfg).metrics["services"]["localization"]

    # 30 particles instead of the service's 200: another filter, other errors.
    assert run({"particles": 30})["position_rmse_m"] != run({})["position_rmse_m"]
    with pytest.raises(InputError) as info:
        run({"particles": 30}, estimator="ekf")
    assert info.value.field == "estimator_params.ekf.particles"


def _lifetime_error_by_walking(times, positions, t0, a, b, predicted, range_m, cap_s):
    """One prediction's error, or None when censored, by walking the steps one by one
    (the definition in :func:`lifetime_errors`' docstring, written as a scalar loop)."""
    k = next((k for k, t in enumerate(times) if t >= t0), len(times))
    start = k
    for k in range(start, len(times)):
        d = float(np.hypot(*(positions[k, a] - positions[k, b])))
        if d > range_m:
            if k == start:
                crossing = times[k]
            else:
                d_prev = float(np.hypot(*(positions[k - 1, a] - positions[k - 1, b])))
                frac = (range_m - d_prev) / (d - d_prev) if d > d_prev else 0.0
                frac = min(max(frac, 0.0), 1.0)
                crossing = times[k - 1] + frac * (times[k] - times[k - 1])
            return min(predicted, cap_s) - min(max(crossing - t0, 0.0), cap_s)
    if times[-1] - t0 >= cap_s:
        return min(predicted, cap_s) - cap_s
    return None


@pytest.mark.parametrize("cap_s", [np.inf, 4.0])
def test_lifetime_errors_match_a_step_by_step_walk(cap_s: float) -> None:
    rng = np.random.default_rng(7)
    times = np.arange(40) * 0.5
    positions = np.cumsum(rng.normal(0.0, 40.0, (40, 6, 2)), axis=0) + 150.0
    n_pred = 300  # many predictions about few links, as a run makes them
    a = rng.integers(0, 6, n_pred)
    b = (a + rng.integers(1, 6, n_pred)) % 6
    t0 = rng.uniform(-1.0, 21.0, n_pred)
    predicted = rng.uniform(0.0, 10.0, n_pred)
    expected = [
        _lifetime_error_by_walking(times, positions, *args, 250.0, cap_s)
        for args in zip(t0, a, b, predicted, strict=True)
    ]
    for chunk in (2048, 2):  # links in one block or in many
        errors, censored = lifetime_errors(
            times, positions, t0, a, b, predicted, 250.0, cap_s, chunk=chunk
        )
        known = [e for e in expected if e is not None]
        assert censored == len(expected) - len(known) > 0
        np.testing.assert_allclose(errors, known, rtol=0, atol=1e-9)


def test_lifetime_error_of_nodes_moving_apart_at_constant_speed() -> None:
    # b moves away from a at 10 m/s from 200 m: out of the 250 m range at t = 5 s.
    times = np.arange(0.0, 10.01, 1.0)
    positions = np.zeros((times.size, 2, 2))
    positions[:, 1, 0] = 200.0 + 10.0 * times
    errors, censored = lifetime_errors(
        times,
        positions,
        np.array([0.0, 2.5]),
        np.array([0, 1]),
        np.array([1, 0]),
        np.array([4.0, 3.0]),
        250.0,
    )
    assert censored == 0
    np.testing.assert_allclose(errors, [4.0 - 5.0, 3.0 - 2.5], atol=1e-12)
    assert lifetime_errors(
        times, positions, np.zeros(0), np.zeros(0, int), np.zeros(0, int), np.zeros(0), 250.0
    )[0].shape == (0,)
