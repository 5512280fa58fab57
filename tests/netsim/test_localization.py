"""The batched on-board localization service."""

from __future__ import annotations

import numpy as np
import pytest

from ugvnet.config_io import build_model
from ugvnet.errors import InputError
from ugvnet.netsim.localization import (
    BatchedLocalizer,
    LocalizationParams,
    estimate_events,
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
