r"""Bootstrap (SIR) particle filter, vectorised over particles *and* realizations.

Particles are one array of shape (B, Np, n); nothing loops over particles or realizations.
One step (Gordon, Salmond & Smith 1993; Arulampalam et al. 2002):

1. *Predict* with the transition prior (Eq. 1/3):
   :math:`x^{(i)}_k = F x^{(i)}_{k-1} + G u_k + c + L\varepsilon^{(i)}`, with
   :math:`L L^T = Q` from the eigen-decomposition of Q (only its r non-zero eigen-directions
   are sampled: Q of Eq. 3 has rank 2, rank 4 with the unknown command folded in).
2. *Weight* in the log domain, over the observed components only:
   :math:`\log w^{(i)} \mathrel{+}= -\tfrac12 (z-h(x^{(i)}))^T R^{-1}(z-h(x^{(i)}))`,
   normalised with log-sum-exp.
3. *Report* prior and posterior moments from the weighted particles, the innovation
   :math:`\nu = z - \hat z` with :math:`\hat z = \sum_i w^{(i)}_{k-1} h(x^{(i)}_k)` (the
   predicted-measurement mean under the prior weights) and
   :math:`S = \sum_i w^{(i)}_{k-1}(h^{(i)}-\hat z)(h^{(i)}-\hat z)^T + R`, the covariance of
   the predicted measurement: the particle analogue of the EKF's :math:`HP^-H^T+R`.
4. *Resample* (systematic, one uniform per realization) those realizations whose effective
   sample size :math:`1/\sum_i (w^{(i)})^2` falls below ``resample_threshold · Np``;
   optionally *regularise* the resampled particles (Musso, Oudjane & Le Gland 2001): add
   :math:`h_{opt} D \varepsilon` with :math:`DD^T` the weighted particle covariance and
   :math:`h_{opt} = (4/(N_p(n+2)))^{1/(n+4)}` (Gaussian kernel), or *roughen* them
   (Gordon et al. 1993): add :math:`N(0, (K E_j N_p^{-1/n})^2)` per state component j, E_j
   its particle range.

Why the rank-2 Q matters: each step injects diversity only along the two directions of
B_w (acceleration-driven); the other four state directions are refreshed only through the
dynamics (the pair (F, B_w) is controllable, so after three steps every direction has
received noise). After resampling, duplicated particles therefore stay identical in part
of the state space for a few steps; regularisation or roughening counteract that
impoverishment at the cost of a small bias (the kernel widens the posterior by a factor
1 + h_opt² ≈ 1.15 at 1000 particles). Regularisation is the default: on the §5.1
random-command scenario (100 runs x 300 s, benchmarks/estimator_consistency.py) plain SIR
with 1000 particles has a time-averaged NEES of 170 (expected 6), the regularised filter
7.05 (docs/estimators.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ugvnet.errors import require
from ugvnet.estimation.base import Estimator, LinearTransition, MeasurementModel, StepOutput
from ugvnet.estimation.registry import EstimatorOptions
from ugvnet.estimation.ukf import masked_covariance, symmetrize, validate_prior

#: Jitter choices after resampling.
JITTER_CHOICES = ("none", "regularise", "roughen")


def noise_factor(Q: np.ndarray, rel_tol: float = 1e-12) -> np.ndarray:
    """L (n, r) with L L^T = Q over the r eigen-directions of Q above rel_tol · max eigenvalue."""
    vals, vecs = np.linalg.eigh(symmetrize(np.asarray(Q, dtype=float)))
    keep = vals > rel_tol * max(float(vals.max()), 0.0)
    return vecs[:, keep] * np.sqrt(vals[keep])


def systematic_resample(rng: np.random.Generator, weights: np.ndarray) -> np.ndarray:
    """Systematic resampling of each row of ``weights`` (B, Np); returns indices (B, Np).

    One uniform u_b per row; the points (u_b + i)/Np, i = 0..Np-1, are located in the row's
    cumulative weights. All rows are searched at once by offsetting row b by b (each row's
    cumulative weights lie in [0, 1]).
    """
    B, Np = weights.shape
    cdf = np.cumsum(weights, axis=1)
    cdf /= cdf[:, -1:]
    cdf[:, -1] = 1.0
    offsets = np.arange(B)[:, None]
    points = (rng.random((B, 1)) + np.arange(Np)) / Np
    flat = np.searchsorted((cdf + offsets).ravel(), (points + offsets).ravel(), side="right")
    idx = flat.reshape(B, Np) - offsets * Np
    return np.clip(idx, 0, Np - 1)


def weighted_moments(particles: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean (B, n) and covariance (B, n, n) of particles (B, Np, n)."""
    mean = np.matmul(weights[:, None, :], particles)[:, 0]
    d = particles - mean[:, None, :]
    # matmul, not a three-operand einsum: the latter is an order of magnitude slower here
    cov = np.matmul(np.swapaxes(d * weights[:, :, None], 1, 2), d)
    return mean, symmetrize(cov)


def validate_resampling(particles: int, resample_threshold: float) -> None:
    """Check a particle count (an integer >= 1) and an ESS resampling threshold in [0, 1]."""
    require(
        isinstance(particles, int | np.integer)
        and not isinstance(particles, bool)
        and particles >= 1,
        "particles",
        particles,
        "an integer >= 1",
    )
    require(
        isinstance(resample_threshold, int | float) and 0.0 <= resample_threshold <= 1.0,
        "resample_threshold",
        resample_threshold,
        "a number in [0, 1]",
    )


@dataclass
class ParticleState:
    """Particles (B, Np, n) and normalised log-weights (B, Np)."""

    particles: np.ndarray
    log_weights: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        return np.exp(self.log_weights)


class ParticleFilter(Estimator):
    """SIR particle filter with ESS-triggered systematic resampling.

    Parameters
    ----------
    transition, measurement: the models (Eq. 1/3 and Eq. 5).
    rng: the generator every draw comes from (initial particles, noise, resampling).
    particles: Np >= 1 per realization.
    resample_threshold: resample when ESS < threshold · Np; in [0, 1] (0: never, 1: always).
    jitter: ``"regularise"`` (default: Gaussian-kernel regularised PF), ``"roughen"`` or
        ``"none"`` (plain SIR).
    roughening_k: the K of roughening (Gordon et al. suggest 0.2).
    """

    name = "pf"

    def __init__(
        self,
        transition: LinearTransition,
        measurement: MeasurementModel,
        *,
        rng: np.random.Generator,
        particles: int = 2000,
        resample_threshold: float = 0.5,
        jitter: str = "regularise",
        roughening_k: float = 0.2,
    ) -> None:
        validate_resampling(particles, resample_threshold)
        require(jitter in JITTER_CHOICES, "jitter", jitter, " | ".join(JITTER_CHOICES))
        require(roughening_k > 0, "roughening_k", roughening_k, "a number > 0")
        require(isinstance(rng, np.random.Generator), "rng", rng, "a numpy Generator")
        self.transition = transition
        self.measurement = measurement
        self.rng = rng
        self.n_particles = int(particles)
        self.resample_threshold = float(resample_threshold)
        self.jitter = jitter
        self.roughening_k = float(roughening_k)
        self._noise_L = noise_factor(transition.Q)
        self._R = np.asarray(measurement.noise_cov, dtype=float)

    def initial_state(self, x0: np.ndarray, P0: np.ndarray, batch: int) -> ParticleState:
        x, P = validate_prior(x0, P0, self.transition.dim, batch)
        L = np.linalg.cholesky(P)
        eps = self.rng.standard_normal((batch, self.n_particles, x.shape[1]))
        particles = x[:, None, :] + np.einsum("bnk,bik->bin", L, eps)
        log_w = np.full((batch, self.n_particles), -np.log(self.n_particles))
        return ParticleState(particles, log_w)

    def _propagate(self, particles: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        B, Np, n = particles.shape
        tr = self.transition
        # 2-D matmuls (one BLAS call) are much faster than stacked (B, Np, n) ones
        out = (particles.reshape(B * Np, n) @ tr.F.T).reshape(B, Np, n)
        if tr.G is not None and u is not None:
            out += (np.asarray(u, dtype=float) @ tr.G.T)[:, None, :]
        if tr.offset is not None:
            out += tr.offset
        r = self._noise_L.shape[1]
        if r:
            noise = self.rng.standard_normal((B * Np, r)) @ self._noise_L.T
            out += noise.reshape(B, Np, n)
        return out

    def _log_likelihood(self, predicted_z: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Unnormalised log p(z | particle) (B, Np), observed components only."""
        observed = ~np.isnan(z)  # (B, m)
        Rm = masked_covariance(np.broadcast_to(self._R, (z.shape[0], *self._R.shape)), observed)
        Rinv = np.linalg.inv(Rm)
        e = np.where(observed[:, None, :], z[:, None, :] - predicted_z, 0.0)  # (B, Np, m)
        return -0.5 * np.sum(np.matmul(e, Rinv) * e, axis=-1)

    def _jitter(self, particles: np.ndarray, cov: np.ndarray) -> np.ndarray:
        B, Np, n = particles.shape
        eps = self.rng.standard_normal((B, Np, n))
        if self.jitter == "regularise":
            h_opt = (4.0 / (Np * (n + 2.0))) ** (1.0 / (n + 4.0))
            vals, vecs = np.linalg.eigh(cov)
            D = vecs * np.sqrt(np.clip(vals, 0.0, None))[:, None, :]
            return particles + h_opt * np.einsum("bnk,bik->bin", D, eps)
        span = particles.max(axis=1) - particles.min(axis=1)  # (B, n)
        sigma = self.roughening_k * span * Np ** (-1.0 / n)
        return particles + sigma[:, None, :] * eps

    def step(
        self, state: ParticleState, z: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[ParticleState, StepOutput]:
        z = np.asarray(z, dtype=float)
        prior_w = state.weights
        particles = self._propagate(state.particles, u)
        x_prior, P_prior = weighted_moments(particles, prior_w)

        hz = self.measurement.h(particles)  # (B, Np, m)
        z_hat, hz_cov = weighted_moments(hz, prior_w)
        S = hz_cov + self._R
        innovation = z - z_hat  # NaN where missing

        log_w = state.log_weights + self._log_likelihood(hz, z)
        top = log_w.max(axis=1, keepdims=True)
        log_w = log_w - (top + np.log(np.exp(log_w - top).sum(axis=1, keepdims=True)))
        w = np.exp(log_w)
        x_post, P_post = weighted_moments(particles, w)

        ess = 1.0 / np.sum(w * w, axis=1)
        resample = ess < self.resample_threshold * self.n_particles
        if self.resample_threshold >= 1.0:
            resample[:] = True
        if resample.any():
            rows = np.flatnonzero(resample)
            idx = systematic_resample(self.rng, w[rows])
            new = np.take_along_axis(particles[rows], idx[:, :, None], axis=1)
            if self.jitter != "none":
                new = self._jitter(new, P_post[rows])
            particles[rows] = new
            log_w[rows] = -np.log(self.n_particles)
        out = StepOutput(x_prior, P_prior, x_post, P_post, innovation, S)
        return ParticleState(particles, log_w), out


def make_pf(
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions,
    jitter: str = "regularise",
) -> ParticleFilter:
    """Registry factory: ``options.particles``; ``options.extra`` may set ``particles``
    (overrides it), ``resample_threshold``, ``jitter``, ``roughening_k``."""
    extra = options.extra
    return ParticleFilter(
        transition,
        measurement,
        rng=rng,
        particles=extra.get("particles", options.particles),
        resample_threshold=extra.get("resample_threshold", 0.5),
        jitter=extra.get("jitter", jitter),
        roughening_k=extra.get("roughening_k", 0.2),
    )


def make_pf_sir(
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions,
) -> ParticleFilter:
    """Plain SIR (no jitter after resampling), for comparison with the regularised ``pf``."""
    return make_pf(transition, measurement, rng=rng, options=options, jitter="none")


make_pf.settings = (  # type: ignore[attr-defined]
    "particles",
    "resample_threshold",
    "jitter",
    "roughening_k",
)
make_pf_sir.settings = ("particles", "resample_threshold")  # type: ignore[attr-defined]
