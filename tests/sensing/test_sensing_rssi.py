"""RSSI measurement model of Eq. 5 and its Jacobian (Eq. 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.sensing.layouts import default_tracking_layout
from ugvnet.sensing.rssi import RssiSensor


def _sensor(**kw) -> RssiSensor:
    return RssiSensor.create(default_tracking_layout(), z0_db=[90, 88, 91, 90, 87, 92, 90], **kw)


def _random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.normal(size=(n, 6)) * [800, 10, 2, 800, 10, 2] + [3900, 0, 0, 9300, 0, 0]
    return x


def test_h_is_eq5() -> None:
    sensor = _sensor(eta=3.0)
    x = _random_states(np.random.default_rng(0), 50)
    d = np.hypot(
        x[:, None, 0] - sensor.stations_m[None, :, 0], x[:, None, 3] - sensor.stations_m[None, :, 1]
    )
    np.testing.assert_allclose(sensor.h(x), sensor.z0_db - 30.0 * np.log10(d), atol=1e-10)
    assert sensor.h(x[0]).shape == (7,) and sensor.h(x.reshape(5, 10, 6)).shape == (5, 10, 7)


def test_jacobian_matches_central_finite_differences() -> None:
    sensor = _sensor(eta=3.0)
    rng = np.random.default_rng(1)
    x = _random_states(rng, 200)
    # Keep states at least 20 m from every station (the floor makes h flat inside 1 m).
    d = np.hypot(x[:, None, 0] - sensor.stations_m[:, 0], x[:, None, 3] - sensor.stations_m[:, 1])
    x = x[d.min(axis=1) > 20.0]
    H = sensor.jacobian(x)
    assert H.shape == (x.shape[0], 7, 6)
    step = 1e-3  # metres: truncation ~ (step / d)^2 < 1e-8 relative, round-off ~ 1e-11
    fd = np.empty_like(H)
    for j in range(6):
        e = np.zeros(6)
        e[j] = step
        fd[..., j] = (sensor.h(x + e) - sensor.h(x - e)) / (2 * step)
    rel = np.linalg.norm(H - fd, axis=(1, 2)) / np.linalg.norm(fd, axis=(1, 2))
    assert rel.max() < 1e-6
    # h depends on position only: the velocity and acceleration columns are exactly zero.
    np.testing.assert_array_equal(H[..., [1, 2, 4, 5]], 0.0)


def test_floor_keeps_values_finite_on_top_of_a_station() -> None:
    sensor = _sensor(eta=3.0, min_distance_m=1.0)
    st = sensor.stations_m[2]
    x = np.array([st[0], 0.0, 0.0, st[1], 0.0, 0.0])
    z = sensor.h(x)
    assert np.all(np.isfinite(z))
    assert z[2] == pytest.approx(sensor.z0_db[2])  # 10 eta log10(1 m) = 0
    H = sensor.jacobian(x)
    assert np.all(np.isfinite(H)) and np.all(H[2] == 0.0)
    assert np.all(np.isfinite(sensor.measure(np.random.default_rng(0), x)))
    # Just inside the floor h is flat; just outside it follows Eq. 5 again.
    x_in = x + np.array([0.5, 0, 0, 0, 0, 0])
    x_out = x + np.array([2.0, 0, 0, 0, 0, 0])
    assert sensor.h(x_in)[2] == pytest.approx(sensor.z0_db[2])
    assert sensor.h(x_out)[2] == pytest.approx(sensor.z0_db[2] - 30 * math.log10(2.0))


def test_missed_measurements_are_nan_with_the_right_frequency() -> None:
    sensor = _sensor(p_miss=0.2)
    x = _random_states(np.random.default_rng(2), 20000)
    z = sensor.measure(np.random.default_rng(3), x)
    miss = np.isnan(z)
    n = miss.shape[0]
    sd = math.sqrt(0.2 * 0.8 / n)
    # Per station (independent Bernoulli(0.2) per component): 5 standard errors.
    np.testing.assert_allclose(miss.mean(axis=0), 0.2, atol=5 * sd)
    # Independent across stations: P(two given stations both missing) = 0.04.
    both = (miss[:, 0] & miss[:, 1]).mean()
    assert abs(both - 0.04) < 5 * math.sqrt(0.04 * 0.96 / n)
    assert not np.isnan(_sensor().measure(np.random.default_rng(3), x)).any()


def test_shadowing_has_std_sigma_v_and_zero_mean() -> None:
    sensor = _sensor(sigma_v_db=4.0)
    x = np.broadcast_to(_random_states(np.random.default_rng(4), 1), (50000, 6))
    resid = sensor.measure(np.random.default_rng(5), x) - sensor.h(x)
    n = resid.shape[0]
    # Sample sd of n normals has standard error sigma / sqrt(2 n); the mean sigma / sqrt(n).
    np.testing.assert_allclose(resid.std(axis=0, ddof=1), 4.0, atol=5 * 4.0 / math.sqrt(2 * n))
    np.testing.assert_allclose(resid.mean(axis=0), 0.0, atol=5 * 4.0 / math.sqrt(n))
    np.testing.assert_allclose(sensor.noise_cov, 16.0 * np.eye(7))
    # Components are independent: off-diagonal sample correlations near zero.
    c = np.corrcoef(resid.T)
    assert np.abs(c[~np.eye(7, dtype=bool)]).max() < 5 / math.sqrt(n)


def test_same_seed_same_measurements() -> None:
    sensor = _sensor(p_miss=0.1)
    x = _random_states(np.random.default_rng(0), 10)
    a = sensor.measure(np.random.default_rng(9), x)
    b = sensor.measure(np.random.default_rng(9), x)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"eta": 0.0}, "sensing.eta"),
        ({"sigma_v_db": -1.0}, "sensing.sigma_v_db"),
        ({"p_miss": 1.0}, "sensing.p_miss"),
        ({"min_distance_m": 0.0}, "sensing.min_distance_m"),
    ],
)
def test_bad_parameters_raise_input_error(kwargs: dict, field: str) -> None:
    with pytest.raises(InputError) as err:
        _sensor(**kwargs)
    assert err.value.field == field
    with pytest.raises(InputError) as err:
        RssiSensor(stations_m=np.zeros((3, 2)), z0_db=np.zeros(2))
    assert err.value.field == "sensing.z0_db"


@pytest.mark.parametrize("batch", [1, 5, 300])
def test_fused_batch_last_evaluation_equals_h_and_jacobian(batch: int) -> None:
    """h_and_jacobian_columns (what the EKF calls) must give h and the Jacobian's position
    columns bit for bit, the distance floor included, and the other columns must be zero."""
    sensor = _sensor(eta=3.0, min_distance_m=2.0)
    x = _random_states(np.random.default_rng(4), batch)
    x[0, [0, 3]] = sensor.stations_m[1]  # on a station
    if batch > 1:
        x[1, [0, 3]] = sensor.stations_m[4] + [1.0, -1.2]  # inside the 2 m floor
        x[2, [0, 3]] = sensor.stations_m[4] + [2.0, 0.0]  # on its edge (outside: d2 == floor)
    assert sensor.jacobian_columns == (0, 3)
    h, cols = sensor.h_and_jacobian_columns(np.ascontiguousarray(x.T))
    H = sensor.jacobian(x)
    assert h.shape == (7, batch) and cols.shape == (2, 7, batch)
    np.testing.assert_array_equal(h, sensor.h(x).T)
    np.testing.assert_array_equal(cols[0], H[..., 0].T)
    np.testing.assert_array_equal(cols[1], H[..., 3].T)
    np.testing.assert_array_equal(np.delete(H, sensor.jacobian_columns, axis=-1), 0.0)
    assert np.all(cols[:, 1, 0] == 0.0) and np.all(H[0, 1] == 0.0)
    if batch > 1:
        assert np.all(cols[:, 4, 1] == 0.0) and cols[0, 4, 2] != 0.0 and cols[1, 4, 2] == 0.0
