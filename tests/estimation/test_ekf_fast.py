"""The EKF's reduced (two-column, information-form) update against the general m x m update
and against a textbook Joseph-form update computed independently with np.linalg."""

from dataclasses import dataclass

import numpy as np
import pytest

from ugvnet.estimation import ekf as ekf_module
from ugvnet.estimation.base import LinearTransition
from ugvnet.estimation.ekf import ExtendedKalmanFilter, GaussianState
from ugvnet.estimation.models import gauss_markov_transition
from ugvnet.mobility.gauss_markov import GaussMarkovModel
from ugvnet.sensing.rssi import RssiSensor

STATIONS = np.array([[3000.0, 8500.0], [4800.0, 8800.0], [3900.0, 10200.0], [3500.0, 9400.0]])
X0_HAT = np.array([3400.0, 5.0, 0.0, 8700.0, 8.0, 0.0])
P0 = np.diag([400.0**2, 15.0**2, 5.0**2, 400.0**2, 15.0**2, 5.0**2])


def _general_filter(monkeypatch, transition, measurement) -> ExtendedKalmanFilter:
    """A filter that never takes the reduced path (R treated as non-diagonal)."""
    with monkeypatch.context() as patch:
        patch.setattr(ekf_module, "_is_diagonal", lambda R: False)
        flt = ExtendedKalmanFilter(transition, measurement)
    assert flt._R_inv_diag is None
    return flt


def _random_spd(rng, batch: int, n: int, scale: float) -> np.ndarray:
    A = rng.standard_normal((batch, n, n))
    return (A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(n)) * scale


def _textbook_joseph(x, P, z, h, H, R):
    """One realization: update on the observed rows only, gain by np.linalg.inv."""
    o = np.isfinite(z)
    if not o.any():
        return x.copy(), P.copy()
    Ho, Ro = H[o], R[np.ix_(o, o)]
    S = Ho @ P @ Ho.T + Ro
    K = P @ Ho.T @ np.linalg.inv(S)
    IKH = np.eye(len(x)) - K @ Ho
    return x + K @ (z[o] - h[o]), IKH @ P @ IKH.T + K @ Ro @ K.T


def _step_inputs(seed: int, batch: int):
    """Priors around the stations, one of them exactly on a station (distance floor: zero
    Jacobian row, flat h), with missing components and a member with no measurement."""
    rng = np.random.default_rng(seed)
    sensor = RssiSensor.create(STATIONS, 90.0, eta=3.0, sigma_v_db=4.0)
    x = X0_HAT + rng.normal(0.0, 400.0, (batch, 6)) * np.array([1, 0.02, 0.01, 1, 0.02, 0.01])
    P = _random_spd(rng, batch, 6, 300.0)
    z = sensor.h(x) + rng.normal(0.0, 4.0, (batch, STATIONS.shape[0]))
    z[rng.random(z.shape) < 0.3] = np.nan
    z[1] = np.nan  # nothing observed
    return sensor, x, P, z


def test_reduced_update_equals_textbook_joseph_form() -> None:
    """A single update (identity transition, Q = 0, so the prior is the given state) from
    the fast path, member by member against the textbook Joseph form."""
    sensor, x, P, z = _step_inputs(seed=1, batch=12)
    # Member 0: the prior sits exactly on station 3 (and inside its 1 m floor at the
    # predicted position, as the filter evaluates h and H there).
    x[0, [0, 3]] = STATIONS[3]
    tr = LinearTransition(F=np.eye(6), Q=np.zeros((6, 6)))
    flt = ExtendedKalmanFilter(tr, sensor)
    assert flt._R_inv_diag is not None  # the reduced path is available
    state, out = flt.step(GaussianState(x=x, P=P), z)
    assert np.all(sensor.jacobian(x)[0, 3] == 0.0)
    for b in range(x.shape[0]):
        xb, Pb = _textbook_joseph(
            x[b], P[b], z[b], sensor.h(x[b]), sensor.jacobian(x[b]), sensor.noise_cov
        )
        scale = np.abs(P[b]).max()
        np.testing.assert_allclose(out.x_post[b], xb, rtol=1e-10, atol=1e-10 * np.abs(xb).max())
        np.testing.assert_allclose(out.P_post[b], Pb, rtol=1e-10, atol=1e-10 * scale)
    np.testing.assert_array_equal(out.x_post[1], x[1])  # no measurement: no change
    np.testing.assert_array_equal(out.P_post[1], P[1])
    H = sensor.jacobian(x)
    S_ref = H @ P @ np.swapaxes(H, 1, 2) + sensor.noise_cov
    np.testing.assert_allclose(out.S, S_ref, rtol=1e-10, atol=1e-10 * np.abs(S_ref).max())


def test_fast_and_general_paths_agree_in_one_step(monkeypatch) -> None:
    sensor, x, P, z = _step_inputs(seed=2, batch=16)
    tr = gauss_markov_transition(GaussMarkovModel(), "unknown")
    # Member 3 is predicted onto station 0 (inside the distance floor: zero Jacobian row).
    target = x[3].copy()
    target[[0, 3]] = STATIONS[0]
    x[3] = np.linalg.solve(tr.F, target - tr.offset)
    assert np.all(sensor.jacobian(x[3] @ tr.F.T + tr.offset)[0] == 0.0)
    fast = ExtendedKalmanFilter(tr, sensor)
    general = _general_filter(monkeypatch, tr, sensor)
    _, a = fast.step(GaussianState(x=x, P=P), z)
    _, b = general.step(GaussianState(x=x, P=P), z)
    for name in ("x_prior", "P_prior", "x_post", "P_post", "S"):
        A, Bv = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(A, Bv, rtol=1e-10, atol=1e-10 * np.abs(Bv).max())
    np.testing.assert_array_equal(np.isnan(a.innovation), np.isnan(z))
    np.testing.assert_allclose(a.innovation, b.innovation, rtol=1e-12)


@pytest.mark.parametrize("p_miss", [0.0, 0.4])
def test_fast_and_general_paths_agree_over_a_run(monkeypatch, p_miss) -> None:
    rng = np.random.default_rng(7)
    model = GaussMarkovModel()
    sensor = RssiSensor.create(STATIONS, 90.0, eta=3.0, sigma_v_db=4.0, p_miss=p_miss)
    traj = model.simulate(rng, 8, 120, rng.multivariate_normal(X0_HAT, P0, size=8))
    z = sensor.measure(rng, traj.states[:, 1:])
    z[2, 40:60] = np.nan  # a realization with 20 steps without any measurement
    tr = gauss_markov_transition(model, "known")
    fast = ExtendedKalmanFilter(tr, sensor).run(z, X0_HAT, P0, traj.commands)
    general = _general_filter(monkeypatch, tr, sensor).run(z, X0_HAT, P0, traj.commands)
    for name in ("x_prior", "P_prior", "x_post", "P_post", "S"):
        A, Bv = getattr(fast, name), getattr(general, name)
        np.testing.assert_allclose(A, Bv, rtol=1e-10, atol=1e-10 * np.abs(Bv).max())
    np.testing.assert_array_equal(np.isnan(fast.innovations), np.isnan(z))


def test_fast_path_keeps_covariances_exactly_symmetric() -> None:
    sensor, x, P, z = _step_inputs(seed=3, batch=20)
    tr = gauss_markov_transition(GaussMarkovModel(), "unknown")
    _, out = ExtendedKalmanFilter(tr, sensor).step(GaussianState(x=x, P=P), z)
    for A in (out.P_prior, out.P_post, out.S):
        assert np.array_equal(A, np.swapaxes(A, 1, 2))
    assert np.linalg.eigvalsh(out.P_post).min() > 0


def test_run_equals_stepping_by_hand() -> None:
    """run() writes each step in place; it must give exactly what step() gives."""
    rng = np.random.default_rng(4)
    model = GaussMarkovModel()
    sensor = RssiSensor.create(STATIONS, 90.0, eta=3.0, sigma_v_db=4.0, p_miss=0.2)
    traj = model.simulate(rng, 5, 40, np.tile(X0_HAT, (5, 1)))
    z = sensor.measure(rng, traj.states[:, 1:])
    flt = ExtendedKalmanFilter(gauss_markov_transition(model, "known"), sensor)
    res = flt.run(z, X0_HAT, P0, traj.commands)
    state = flt.initial_state(X0_HAT, P0, 5)
    for k in range(z.shape[1]):
        state, out = flt.step(state, z[:, k], traj.commands[:, k])
        np.testing.assert_array_equal(res.x_prior[:, k], out.x_prior)
        np.testing.assert_array_equal(res.P_prior[:, k], out.P_prior)
        np.testing.assert_array_equal(res.x_post[:, k], out.x_post)
        np.testing.assert_array_equal(res.P_post[:, k], out.P_post)
        np.testing.assert_array_equal(res.S[:, k], out.S)
        np.testing.assert_array_equal(res.innovations[:, k], out.innovation)
    assert res.P_post.shape == (5, 40, 6, 6) and res.S.shape == (5, 40, 4, 4)


@pytest.mark.parametrize("general", [False, True])
def test_steps_give_runs_values_without_storing_them(monkeypatch, general) -> None:
    """steps() reuses two covariance buffers; every step must still equal run()'s, on the
    reduced and on the general update path, with and without S."""
    rng = np.random.default_rng(9)
    model = GaussMarkovModel()
    sensor = RssiSensor.create(STATIONS, 90.0, eta=3.0, sigma_v_db=4.0, p_miss=0.2)
    traj = model.simulate(rng, 6, 30, np.tile(X0_HAT, (6, 1)))
    z = sensor.measure(rng, traj.states[:, 1:])
    tr = gauss_markov_transition(model, "known")
    flt = _general_filter(monkeypatch, tr, sensor) if general else ExtendedKalmanFilter(tr, sensor)
    res = flt.run(z, X0_HAT, P0, traj.commands)
    seen = []
    for step in flt.steps(z, X0_HAT, P0, traj.commands):
        k = step.k
        seen.append(k)
        for name, got in (("x_prior", step.x_prior), ("x_post", step.x_post),
                          ("innovations", step.innovation)):  # fmt: skip
            np.testing.assert_array_equal(np.moveaxis(got, -1, 0), getattr(res, name)[:, k])
        for name, got in (("P_prior", step.P_prior), ("P_post", step.P_post), ("S", step.S)):
            assert got is not None
            np.testing.assert_array_equal(np.moveaxis(got, -1, 0), getattr(res, name)[:, k])
    assert seen == list(range(30))
    means = [s.x_post.copy() for s in flt.steps(z, X0_HAT, P0, traj.commands, False)]
    np.testing.assert_array_equal(np.moveaxis(np.stack(means), -1, 0), res.x_post)


@dataclass(frozen=True)
class _PositionOnly:
    """z = x position + noise: one non-zero Jacobian column (the reduced path pads it)."""

    R: np.ndarray

    @property
    def dim(self) -> int:
        return 1

    @property
    def noise_cov(self) -> np.ndarray:
        return self.R

    def h(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[..., :1].copy()

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        H = np.zeros((*np.shape(x)[:-1], 1, 6))
        H[..., 0, 0] = 1.0
        return H


def test_one_column_jacobian_is_the_kalman_filter() -> None:
    rng = np.random.default_rng(5)
    model = GaussMarkovModel(vmax=None)
    tr = gauss_markov_transition(model, "unknown")
    meas = _PositionOnly(R=np.array([[25.0]]))
    z = rng.normal(0.0, 30.0, (3, 50, 1)).cumsum(axis=1)
    z[rng.random(z.shape) < 0.3] = np.nan
    x0 = np.zeros(6)
    res = ExtendedKalmanFilter(tr, meas).run(z, x0, P0)
    H = np.zeros((1, 6))
    H[0, 0] = 1.0
    for r in range(3):
        x, P = x0.copy(), P0.copy()
        for k in range(z.shape[1]):
            x = tr.F @ x + tr.offset
            P = tr.F @ P @ tr.F.T + tr.Q
            x, P = _textbook_joseph(x, P, z[r, k], H @ x, H, meas.R)
            np.testing.assert_allclose(res.x_post[r, k], x, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(res.P_post[r, k], P, rtol=1e-9, atol=1e-9 * P.max())


def test_one_realization_reproduces_the_batch_with_many_stations() -> None:
    """With m >= 8 NumPy would sum one realization's components pairwise and the batch row
    by row; the filter sums in one order, so B = 1 reproduces the batch bit for bit."""
    rng = np.random.default_rng(6)
    stations = np.column_stack([rng.uniform(2000, 6000, 9), rng.uniform(7000, 11000, 9)])
    sensor = RssiSensor.create(stations, 90.0, eta=3.0, sigma_v_db=4.0, p_miss=0.2)
    model = GaussMarkovModel()
    traj = model.simulate(rng, 6, 100, rng.multivariate_normal(X0_HAT, P0, size=6))
    z = sensor.measure(rng, traj.states[:, 1:])
    flt = ExtendedKalmanFilter(gauss_markov_transition(model, "unknown"), sensor)
    batched = flt.run(z, X0_HAT, P0)
    for r in range(z.shape[0]):
        single = flt.run(z[r : r + 1], X0_HAT, P0)
        for name in ("x_post", "P_post", "S"):
            A, Bv = getattr(batched, name)[r], getattr(single, name)[0]
            np.testing.assert_array_equal(A, Bv)


@dataclass(frozen=True)
class _DenseJacobianOnly:
    """The RSSI sensor seen only through h, jacobian and noise_cov (no fused evaluation)."""

    sensor: RssiSensor

    @property
    def dim(self) -> int:
        return self.sensor.dim

    @property
    def noise_cov(self) -> np.ndarray:
        return self.sensor.noise_cov

    def h(self, x: np.ndarray) -> np.ndarray:
        return self.sensor.h(x)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.sensor.jacobian(x)


@pytest.mark.parametrize("p_miss", [0.0, 0.3])
def test_fused_column_evaluation_changes_no_bit(p_miss) -> None:
    """The RSSI sensor's fused h and Jacobian columns feed the reduced update directly; the
    filter must give exactly what it gives from the dense Jacobian (columns searched)."""
    rng = np.random.default_rng(11)
    model = GaussMarkovModel()
    sensor = RssiSensor.create(STATIONS, 90.0, eta=3.0, sigma_v_db=4.0, p_miss=p_miss)
    traj = model.simulate(rng, 7, 80, rng.multivariate_normal(X0_HAT, P0, size=7))
    z = sensor.measure(rng, traj.states[:, 1:])
    tr = gauss_markov_transition(model, "known")
    fused = ExtendedKalmanFilter(tr, sensor)
    dense = ExtendedKalmanFilter(tr, _DenseJacobianOnly(sensor))
    assert fused._columns_model is sensor and dense._columns_model is None
    a = fused.run(z, X0_HAT, P0, traj.commands)
    b = dense.run(z, X0_HAT, P0, traj.commands)
    for name in ("x_prior", "P_prior", "x_post", "P_post", "innovations", "S"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
