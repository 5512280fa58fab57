r"""Unscented Kalman filter (scaled unscented transform), batched over B problems.

The transition is linear (Eq. 1/3), so the prediction is the *exact* linear one

.. math::  \hat x^- = F\hat x + G u + c, \qquad P^- = F P F^T + Q ,

which is what a full unscented transform of a linear map returns for any sigma-point set
(the UT is exact for linear functions). That also makes the rank-2 process noise Q of Eq. 3
harmless: no square root of Q is ever taken. The nonlinear RSSI map of Eq. 5 is handled by
the scaled unscented transform (Julier 2002; Wan & van der Merwe 2000), with sigma points
redrawn from :math:`(\hat x^-, P^-)`:

.. math::
    \lambda = \alpha^2 (n+\kappa) - n, \quad
    \chi_0 = \hat x^-, \quad \chi_{\pm i} = \hat x^- \pm \big(\sqrt{(n+\lambda)P^-}\big)_i,

    W^m_0 = \frac{\lambda}{n+\lambda}, \quad W^c_0 = W^m_0 + 1 - \alpha^2 + \beta, \quad
    W^m_{\pm i} = W^c_{\pm i} = \frac{1}{2(n+\lambda)},

    \hat z = \sum W^m_j h(\chi_j), \quad
    S = \sum W^c_j (h(\chi_j)-\hat z)(\cdot)^T + R, \quad
    C = \sum W^c_j (\chi_j - \hat x^-)(h(\chi_j)-\hat z)^T,

    K = C S^{-1}, \quad \hat x = \hat x^- + K(z - \hat z), \quad P = P^- - K S K^T .

Defaults α = 1, β = 0, κ = 3 − n (Julier & Uhlmann's original set), see docs/estimators.md.
Along a principal axis of P⁻, the UT returns the exact mean and variance of any *quadratic*
h of a Gaussian iff α²(n + κ − 1) + β = 2 (derived in the docs, checked in the tests). Two
common sets meet it: this one (points at ±√3 σ, matching the Gaussian's fourth moment along
each axis) and Wan & van der Merwe's α = 1e-3, β = 2, κ = 0 (points within ~α√n σ, a local,
second-order filter). On the §5.1 scenario both give the same error after convergence and
consistency within 10 %, but the wide set cuts the position RMSE of the first 50 s (400 m
prior, strongest nonlinearity) by 12-23 %; hence the default. Its centre weight is
negative (W_0 = −1 for n = 6), so positive definiteness of S rests on R and the sigma-point
square root falls back to a clipped eigen-decomposition if P⁻ ever loses definiteness.
With small α the weights are of order 1/α²; the sums are taken on deviations from the
centre point so they do not cancel catastrophically.

Missing measurement components (NaN) are skipped: their rows/columns of S are replaced by
the identity and their innovation and cross-covariance columns by zero, which gives
exactly the update with the observed components only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ugvnet.errors import InputError, require
from ugvnet.estimation.base import Estimator, LinearTransition, MeasurementModel, StepOutput
from ugvnet.estimation.ekf import GaussianState
from ugvnet.estimation.registry import EstimatorOptions

# --------------------------------------------------------------------------------------
# Helpers shared by the estimators of this package (UKF, PF, IMM)
# --------------------------------------------------------------------------------------


def symmetrize(P: np.ndarray) -> np.ndarray:
    """(P + P^T)/2 over the last two axes."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def masked_covariance(S: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Covariance with missing components decoupled: rows/columns -> identity.

    ``S`` (..., m, m), ``observed`` (..., m) bool. With the innovation of a missing component
    set to zero, any quadratic form, solve or determinant with the result equals the one over
    the observed sub-block only (the identity block contributes nothing / a factor 1).
    """
    both = observed[..., :, None] & observed[..., None, :]
    eye = np.eye(S.shape[-1], dtype=bool)
    return np.where(both, S, np.where(eye, 1.0, 0.0))


def gaussian_log_likelihood(innovation: np.ndarray, S: np.ndarray) -> np.ndarray:
    r"""log N(ν; 0, S) over the observed components, shape (...,).

    ``innovation`` (..., m) with NaN for missing components; ``S`` (..., m, m). A problem
    with every component missing gets log-likelihood 0 (the measurement carries nothing).
    """
    observed = ~np.isnan(innovation)
    nu = np.where(observed, innovation, 0.0)
    Sm = masked_covariance(S, observed)
    L = np.linalg.cholesky(Sm)
    w = np.linalg.solve(L, nu[..., None])[..., 0]
    log_det = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1)
    m_obs = observed.sum(axis=-1)
    return -0.5 * ((w * w).sum(axis=-1) + log_det + m_obs * np.log(2.0 * np.pi))


def validate_prior(
    x0: np.ndarray, P0: np.ndarray, n: int, batch: int
) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast x(0|0) to (B, n) and P(0|0) to (B, n, n); InputError unless P0 is SPD."""
    require(int(batch) >= 1, "batch", batch, "an integer >= 1")
    x0 = np.asarray(x0, dtype=float)
    P0 = np.asarray(P0, dtype=float)
    if x0.shape not in ((n,), (batch, n)):
        raise InputError("x0", x0.shape, f"shape ({n},) or ({batch}, {n})")
    if P0.shape not in ((n, n), (batch, n, n)):
        raise InputError("P0", P0.shape, f"shape ({n}, {n}) or ({batch}, {n}, {n})")
    if not np.all(np.isfinite(x0)):
        raise InputError("x0", "non-finite values", "finite numbers")
    if not (np.all(np.isfinite(P0)) and np.allclose(P0, np.swapaxes(P0, -1, -2))):
        raise InputError("P0", "not symmetric/finite", "a symmetric positive definite matrix")
    try:
        np.linalg.cholesky(P0)
    except np.linalg.LinAlgError:
        raise InputError(
            "P0", "not positive definite", "a symmetric positive definite matrix"
        ) from None
    xb = np.broadcast_to(x0, (batch, n)).copy()
    Pb = np.broadcast_to(P0, (batch, n, n)).copy()
    return xb, Pb


def linear_predict(
    transition: LinearTransition, x: np.ndarray, P: np.ndarray, u: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact prediction through the linear transition: (B, n), (B, n, n)."""
    F = transition.F
    x_prior = transition.predict_mean(x, u)
    P_prior = symmetrize(F @ P @ F.T + transition.Q)
    return x_prior, P_prior


def covariance_sqrt(P: np.ndarray) -> np.ndarray:
    """A matrix square root L with L L^T = P, batched (B, n, n).

    Cholesky where it succeeds; problems where P has lost definiteness numerically fall back
    to the symmetric eigen-decomposition with negative eigenvalues clipped to zero.
    """
    try:
        return np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(symmetrize(P))
        return vecs * np.sqrt(np.clip(vals, 0.0, None))[..., None, :]


# --------------------------------------------------------------------------------------
# The filter
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class UnscentedWeights:
    """Scaled-UT weights for dimension n: sigma spread √(n+λ), mean and covariance weights.

    ``mean`` and ``cov`` have shape (2n+1,): index 0 is the centre, then +columns, −columns.
    """

    spread: float
    mean: np.ndarray
    cov: np.ndarray

    @classmethod
    def scaled(cls, n: int, alpha: float, beta: float, kappa: float) -> UnscentedWeights:
        lam = alpha * alpha * (n + kappa) - n
        c = n + lam
        wm = np.full(2 * n + 1, 1.0 / (2.0 * c))
        wc = wm.copy()
        wm[0] = lam / c
        wc[0] = lam / c + 1.0 - alpha * alpha + beta
        return cls(spread=float(np.sqrt(c)), mean=wm, cov=wc)


class UnscentedKalmanFilter(Estimator):
    """Batched UKF: exact linear prediction, scaled-UT measurement update.

    Parameters
    ----------
    transition: the linear transition (Eq. 1/3, possibly with the unknown command folded in).
    measurement: z = h(x) + v (Eq. 5).
    alpha, beta, kappa: scaled-UT parameters (default 1, 0, 3 − n); ``kappa=None`` means
        3 − n. They must give n + λ = α²(n + κ) > 0.
    """

    name = "ukf"

    def __init__(
        self,
        transition: LinearTransition,
        measurement: MeasurementModel,
        *,
        alpha: float = 1.0,
        beta: float = 0.0,
        kappa: float | None = None,
    ) -> None:
        n = transition.dim
        kappa = 3.0 - n if kappa is None else float(kappa)
        require(np.isfinite(alpha) and alpha > 0, "alpha", alpha, "a number > 0")
        require(np.isfinite(beta), "beta", beta, "a finite number")
        require(
            np.isfinite(kappa) and n + kappa > 0,
            "kappa",
            kappa,
            f"a number > {-n} (n + kappa > 0)",
        )
        self.transition = transition
        self.measurement = measurement
        self.alpha, self.beta, self.kappa = float(alpha), float(beta), kappa
        self.weights = UnscentedWeights.scaled(n, self.alpha, self.beta, kappa)

    def initial_state(self, x0: np.ndarray, P0: np.ndarray, batch: int) -> GaussianState:
        x, P = validate_prior(x0, P0, self.transition.dim, batch)
        return GaussianState(x, P)

    def sigma_points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Sigma points (B, 2n+1, n) of the Gaussian (x, P)."""
        cols = self.weights.spread * np.swapaxes(covariance_sqrt(P), -1, -2)  # (B, n, n) rows
        return np.concatenate([x[:, None, :], x[:, None, :] + cols, x[:, None, :] - cols], 1)

    def unscented_update(
        self, x_prior: np.ndarray, P_prior: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Measurement update; returns x_post, P_post, innovation (NaN where missing), S."""
        w = self.weights
        chi = self.sigma_points(x_prior, P_prior)
        Z = self.measurement.h(chi)  # (B, 2n+1, m)
        # Centre on the middle point before weighting: Σ W = 1, and the deviations are small,
        # which avoids cancelling large weighted terms when α is small.
        dZ0 = Z - Z[:, :1]
        z_hat = Z[:, 0] + np.einsum("j,bjm->bm", w.mean, dZ0)
        dZ = Z - z_hat[:, None, :]
        dX = chi - x_prior[:, None, :]
        S = np.einsum("j,bjm,bjl->bml", w.cov, dZ, dZ) + self.measurement.noise_cov
        S = symmetrize(S)
        C = np.einsum("j,bjn,bjm->bnm", w.cov, dX, dZ)
        observed = ~np.isnan(z)
        nu = np.where(observed, z - z_hat, 0.0)
        Sm = masked_covariance(S, observed)
        Cm = C * observed[:, None, :]
        # K = C S^-1, via S^T K^T = C^T (S symmetric)
        K = np.swapaxes(np.linalg.solve(Sm, np.swapaxes(Cm, -1, -2)), -1, -2)
        x_post = x_prior + np.einsum("bnm,bm->bn", K, nu)
        P_post = symmetrize(P_prior - K @ Sm @ np.swapaxes(K, -1, -2))
        innovation = np.where(observed, z - z_hat, np.nan)
        return x_post, P_post, innovation, S

    def step(
        self, state: GaussianState, z: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[GaussianState, StepOutput]:
        x_prior, P_prior = linear_predict(self.transition, state.x, state.P, u)
        x_post, P_post, nu, S = self.unscented_update(x_prior, P_prior, np.asarray(z, float))
        out = StepOutput(x_prior, P_prior, x_post, P_post, nu, S)
        return GaussianState(x_post, P_post), out


def make_ukf(
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions,
) -> UnscentedKalmanFilter:
    """Registry factory; ``options.extra`` may set ``ukf_alpha``, ``ukf_beta``, ``ukf_kappa``."""
    extra = options.extra
    return UnscentedKalmanFilter(
        transition,
        measurement,
        alpha=extra.get("ukf_alpha", 1.0),
        beta=extra.get("ukf_beta", 0.0),
        kappa=extra.get("ukf_kappa"),
    )


make_ukf.settings = ("ukf_alpha", "ukf_beta", "ukf_kappa")  # type: ignore[attr-defined]


#: Deterministic, each realization filtered on its own: a subset of realizations gives
#: those realizations' results (registry.batch_invariant; the chunked summary study).
make_ukf.batch_invariant = True  # type: ignore[attr-defined]
