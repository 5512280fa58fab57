r"""Jump-Markov Rao-Blackwellised particle filter over the command levels.

Each particle carries a *command history* (only its last level r matters, the chain is
first-order) and, conditioned on it, a Gaussian for the continuous state, tracked by the EKF
(Doucet, Gordon & Krishnamurthy 2001; Ristic et al. 2004, ch. 7). The levels are sampled;
the state is not, so far fewer particles are needed than for the bootstrap filter, and none
of its rank-2-noise impoverishment occurs (the state is never resampled as points).

One step for B problems and Np particles, all B·Np·L mode-conditioned EKF steps as one batch
(:func:`ugvnet.estimation.ekf.kalman_update`):

1. For every particle i and level j: predict :math:`(\hat x_i, P_i)` with the known-command
   transition and :math:`u^{(j)}`, update with z, and keep the predictive likelihood
   :math:`\ell_{ij} = N(\nu_{ij}; 0, S_{ij})` over the observed components.
2. *Optimal mode proposal*: draw the new level with probability
   :math:`q_{ij} \propto \Pi_{r_i j}\,\ell_{ij}` (at the first step the chain's initial
   probabilities replace :math:`\Pi_{r_i\cdot}`), and weight
   :math:`w_i \mathrel{*}= \sum_j \Pi_{r_i j}\ell_{ij}` (log domain). The particle keeps the
   EKF posterior of the drawn level.
3. Report moments of the Gaussian mixture over particles; the prior and the innovation
   statistics are those of the predicted mixture over (i, j) with weights
   :math:`w_i\Pi_{r_i j}` (as for the IMM).
4. Resample (systematic) the realizations whose ESS falls below ``resample_threshold · Np``.

The filter ignores any command passed to :meth:`step`: it models the command itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ugvnet.errors import InputError, require
from ugvnet.estimation.base import Estimator, LinearTransition, MeasurementModel, StepOutput
from ugvnet.estimation.ekf import kalman_update
from ugvnet.estimation.imm import mix_moments, require_command_chain, validate_command_chain
from ugvnet.estimation.pf import systematic_resample, validate_resampling
from ugvnet.estimation.registry import EstimatorOptions
from ugvnet.estimation.ukf import gaussian_log_likelihood, symmetrize, validate_prior


@dataclass
class RBPFState:
    """Levels (B, Np) int (-1 before the first step), means (B, Np, n), covariances
    (B, Np, n, n), normalised log-weights (B, Np)."""

    levels: np.ndarray
    x: np.ndarray
    P: np.ndarray
    log_weights: np.ndarray


class RaoBlackwellisedParticleFilter(Estimator):
    """Jump-Markov RBPF: sampled command levels, one EKF per particle.

    Parameters
    ----------
    transition: the known-command transition (G set), as for the IMM.
    measurement: z = h(x) + v.
    levels, mode_transition, initial_probabilities: the command chain, as for the IMM.
    rng: the generator of every draw (levels, resampling).
    particles: Np >= 1 per realization (each costs L EKF steps per time step).
    resample_threshold: resample when ESS < threshold · Np; in [0, 1].
    """

    name = "rbpf"

    def __init__(
        self,
        transition: LinearTransition,
        measurement: MeasurementModel,
        levels: np.ndarray,
        mode_transition: np.ndarray,
        initial_probabilities: np.ndarray,
        *,
        rng: np.random.Generator,
        particles: int = 100,
        resample_threshold: float = 0.5,
    ) -> None:
        if transition.G is None:
            raise InputError("transition.G", None, "a command gain (the known-command transition)")
        validate_resampling(particles, resample_threshold)
        require(isinstance(rng, np.random.Generator), "rng", rng, "a numpy Generator")
        levels, Pi, mu0 = validate_command_chain(
            levels, mode_transition, initial_probabilities, transition.G.shape[1]
        )
        self.transition = transition
        self.measurement = measurement
        self.levels = levels
        self.mode_transition = Pi
        self.initial_probabilities = mu0
        self.rng = rng
        self.n_particles = int(particles)
        self.resample_threshold = float(resample_threshold)
        self._R = np.asarray(measurement.noise_cov, dtype=float)
        # transition rows with an extra "before the first step" row -1 -> initial probabilities
        self._rows = np.vstack([Pi, mu0[None, :]])
        #: G u for every command level, (L, n): the levels' offsets of the prediction.
        self._level_offsets = levels @ transition.G.T

    @property
    def n_modes(self) -> int:
        return int(self.levels.shape[0])

    def initial_state(self, x0: np.ndarray, P0: np.ndarray, batch: int) -> RBPFState:
        x, P = validate_prior(x0, P0, self.transition.dim, batch)
        Np = self.n_particles
        return RBPFState(
            levels=np.full((batch, Np), -1, dtype=np.int64),
            x=np.repeat(x[:, None], Np, axis=1),
            P=np.repeat(P[:, None], Np, axis=1),
            log_weights=np.full((batch, Np), -np.log(Np)),
        )

    def step(
        self, state: RBPFState, z: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[RBPFState, StepOutput]:
        z = np.asarray(z, dtype=float)
        B, Np, n = state.x.shape
        L, m = self.n_modes, z.shape[-1]
        tr = self.transition
        # 1. every (problem, particle, level) EKF step as one batch of B*Np*L
        xp = state.x @ tr.F.T
        if tr.offset is not None:
            xp = xp + tr.offset
        xp = xp[:, :, None, :] + self._level_offsets[None, None]  # (B, Np, L, n)
        Pp = symmetrize(tr.F @ state.P @ tr.F.T + tr.Q)  # (B, Np, n, n), same for all levels
        Pp = np.broadcast_to(Pp[:, :, None], (B, Np, L, n, n))
        flat_x = xp.reshape(-1, n)
        flat_P = np.ascontiguousarray(Pp).reshape(-1, n, n)
        z_rep = np.broadcast_to(z[:, None, None, :], (B, Np, L, m)).reshape(-1, m)
        H = self.measurement.jacobian(flat_x)
        z_pred = self.measurement.h(flat_x)
        x_post, P_post, nu, S = kalman_update(flat_x, flat_P, z_rep, z_pred, H, self._R)
        log_lik = gaussian_log_likelihood(nu, S).reshape(B, Np, L)
        # 2. optimal level proposal and weights (log domain)
        log_prior = np.log(np.maximum(self._rows[state.levels], np.finfo(float).tiny))
        log_joint = log_prior + log_lik  # (B, Np, L)
        top = log_joint.max(axis=2, keepdims=True)
        joint = np.exp(log_joint - top)
        marginal = joint.sum(axis=2)  # (B, Np), times exp(top)
        log_w = state.log_weights + np.log(marginal) + top[..., 0]
        log_w -= log_w.max(axis=1, keepdims=True)
        log_w -= np.log(np.exp(log_w).sum(axis=1, keepdims=True))
        cdf = np.cumsum(joint / marginal[..., None], axis=2)
        draws = self.rng.random((B, Np, 1))
        new_levels = np.minimum((draws >= cdf).sum(axis=2), L - 1)
        pick = new_levels[:, :, None, None]
        xs = np.take_along_axis(x_post.reshape(B, Np, L, n), pick, axis=2)[:, :, 0]
        Ps = np.take_along_axis(P_post.reshape(B, Np, L, n, n), pick[..., None], axis=2)[:, :, 0]
        # 3. reported moments
        w = np.exp(log_w)
        x_c, P_c = mix_moments(w[:, :, None], xs, Ps)
        prior_w = np.exp(state.log_weights)[:, :, None] * np.exp(log_prior)  # (B, Np, L)
        prior_w = prior_w.reshape(B, Np * L, 1)
        x_p, P_p = mix_moments(prior_w, xp.reshape(B, Np * L, n), Pp.reshape(B, Np * L, n, n))
        z_hat_all = z_pred.reshape(B, Np * L, m)
        z_hat, S_c = mix_moments(prior_w, z_hat_all, S.reshape(B, Np * L, m, m))
        out = StepOutput(x_p[:, 0], P_p[:, 0], x_c[:, 0], P_c[:, 0], z - z_hat[:, 0], S_c[:, 0])
        # 4. resampling
        ess = 1.0 / np.sum(w * w, axis=1)
        rows = np.flatnonzero(
            (ess < self.resample_threshold * Np) | (self.resample_threshold >= 1.0)
        )
        if rows.size:
            idx = systematic_resample(self.rng, w[rows])
            new_levels[rows] = np.take_along_axis(new_levels[rows], idx, axis=1)
            xs[rows] = np.take_along_axis(xs[rows], idx[:, :, None], axis=1)
            Ps[rows] = np.take_along_axis(Ps[rows], idx[:, :, None, None], axis=1)
            log_w[rows] = -np.log(Np)
        return RBPFState(new_levels, xs, Ps, log_w), out


def make_rbpf(
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions,
) -> RaoBlackwellisedParticleFilter:
    """Registry factory: the command chain as for the IMM; ``options.extra`` may set
    ``rbpf_particles`` (default 100: each particle costs L EKF steps, so ``options.particles``,
    sized for the bootstrap PF, is not used) and ``resample_threshold``."""
    known, levels, Pi, mu0 = require_command_chain(options, "rbpf")
    return RaoBlackwellisedParticleFilter(
        known,
        measurement,
        levels,
        Pi,
        mu0,
        rng=rng,
        particles=options.extra.get("rbpf_particles", 100),
        resample_threshold=options.extra.get("resample_threshold", 0.5),
    )


make_rbpf.settings = ("rbpf_particles", "resample_threshold")  # type: ignore[attr-defined]
