r"""Interacting multiple model (IMM) filter over the Markov command levels.

The command :math:`u_k` of Eq. 1 is a first-order Markov chain over L levels
:math:`\{u^{(j)}\}` with transition matrix :math:`\Pi_{ij} = P(u_k = u^{(j)} | u_{k-1} =
u^{(i)})` (Mihaylova et al. 2007). Conditioned on the level, the model is the known-command
transition :math:`x_k = F x_{k-1} + G u^{(j)} + w`, so one EKF per level (Blom &
Bar-Shalom 1988) is the estimator the model calls for. One IMM cycle, for B problems at once:

1. *Mixing.* :math:`\bar c_j = \sum_i \Pi_{ij}\mu_i` (at the first step
   :math:`\bar c_j` = the chain's initial probabilities, since z_0 follows u_1),
   :math:`\mu_{i|j} = \Pi_{ij}\mu_i/\bar c_j`,
   :math:`\hat x^{0j} = \sum_i \mu_{i|j}\hat x^i`,
   :math:`P^{0j} = \sum_i \mu_{i|j}\,[P^i + (\hat x^i - \hat x^{0j})(\cdot)^T]`.
2. *Mode-matched filtering.* Each mode's filter (the EKF by default) is started from
   :math:`(\hat x^{0j}, P^{0j})` and stepped with the command :math:`u^{(j)}`; all L modes of
   all B problems run as *one* batched filter of size B·L.
3. *Mode probabilities.* :math:`\mu_j \propto \bar c_j\,N(\nu^j; 0, S^j)`, the Gaussian
   likelihood over the *observed* components only (a fully missing measurement leaves
   :math:`\mu = \bar c`); normalised in the log domain.
4. *Combination.* :math:`\hat x = \sum_j \mu_j\hat x^j`,
   :math:`P = \sum_j\mu_j[P^j + (\hat x^j-\hat x)(\cdot)^T]`. The reported prior is the
   predicted mixture (weights :math:`\bar c_j`, prior moments of each mode); the innovation is
   :math:`z - \sum_j \bar c_j \hat z^j` and S the predicted-measurement mixture covariance
   :math:`\sum_j \bar c_j [S^j + (\hat z^j - \hat z)(\cdot)^T]`, where
   :math:`\hat z^j = z - \nu^j` (for the EKF :math:`h(\hat x^{j-})`), and
   :math:`h(\hat x^{j-})` for missing components.

The IMM ignores any command passed to :meth:`step`: it models the command itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ugvnet.errors import InputError, require
from ugvnet.estimation.base import (
    Estimator,
    FilterResult,
    LinearTransition,
    MeasurementModel,
    StepOutput,
)
from ugvnet.estimation.ekf import ExtendedKalmanFilter
from ugvnet.estimation.registry import EstimatorOptions
from ugvnet.estimation.ukf import gaussian_log_likelihood, symmetrize, validate_prior

#: Builds the filter of one mode from a transition with G set and the measurement model.
ModeFilterFactory = Callable[[LinearTransition, MeasurementModel], Estimator]


def _default_mode_filter(transition: LinearTransition, measurement: MeasurementModel) -> Estimator:
    return ExtendedKalmanFilter(transition, measurement)


def mix_moments(weights: np.ndarray, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moment-match Gaussian mixtures.

    ``weights`` (B, L, J): weight of component i in mixture j (columns sum to 1);
    ``x`` (B, L, n), ``P`` (B, L, n, n). Returns the J mixtures' means (B, J, n) and
    covariances (B, J, n, n).
    """
    mean = np.einsum("bij,bin->bjn", weights, x)
    d = x[:, :, None, :] - mean[:, None, :, :]  # (B, L, J, n)
    cov = np.einsum("bij,binm->bjnm", weights, P) + np.einsum("bij,bijn,bijm->bjnm", weights, d, d)
    return mean, symmetrize(cov)


def validate_command_chain(
    levels: np.ndarray, mode_transition: np.ndarray, initial_probabilities: np.ndarray, inputs: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check a Markov command chain for a multiple-model filter.

    Returns levels (L, inputs), the row-stochastic (L, L) transition matrix and the (L,)
    initial probabilities as float arrays; raises InputError naming the bad one.
    """
    levels = np.atleast_2d(np.asarray(levels, dtype=float))
    L = levels.shape[0]
    require(
        levels.ndim == 2 and levels.shape[1] == inputs and L >= 1,
        "levels",
        levels.shape,
        f"shape (L, {inputs}) with L >= 1",
    )
    Pi = np.asarray(mode_transition, dtype=float)
    require(
        bool(Pi.shape == (L, L) and np.all(Pi >= 0) and np.allclose(Pi.sum(axis=1), 1.0)),
        "mode_transition",
        Pi.shape,
        f"a row-stochastic ({L}, {L}) matrix",
    )
    mu0 = np.asarray(initial_probabilities, dtype=float)
    require(
        bool(mu0.shape == (L,) and np.all(mu0 >= 0) and np.isclose(mu0.sum(), 1.0)),
        "initial_probabilities",
        mu0.shape,
        f"({L},) non-negative probabilities summing to 1",
    )
    return levels, Pi, mu0


def require_command_chain(
    options: EstimatorOptions, estimator: str
) -> tuple[LinearTransition, np.ndarray, np.ndarray, np.ndarray]:
    """Multiple-model filters need the command chain in the registry options: returns
    ``(known_transition, command_levels, command_transition, command_initial)``."""
    transition, levels = options.known_transition, options.command_levels
    Pi, mu0 = options.command_transition, options.command_initial
    if transition is None or levels is None or Pi is None or mu0 is None:
        raise InputError(
            "estimators",
            estimator,
            "a scenario that supplies the command chain (known_transition, command_levels, "
            "command_transition, command_initial)",
        )
    return transition, levels, Pi, mu0


@dataclass
class IMMState:
    """Mode probabilities mu (B, L), mode means x (B, L, n), covariances P (B, L, n, n).

    ``first`` marks the state before the first step (mode prediction uses the chain's
    initial distribution instead of the transition matrix).
    """

    mu: np.ndarray
    x: np.ndarray
    P: np.ndarray
    first: bool = False


class InteractingMultipleModel(Estimator):
    """IMM with one mode-matched filter per command level.

    Parameters
    ----------
    transition: the *known-command* transition (G set; Q the noise without the command),
        e.g. ``gauss_markov_transition(model, "known")``.
    measurement: z = h(x) + v.
    levels: command levels (L, c), c = G.shape[1].
    mode_transition: row-stochastic (L, L) matrix of the level chain.
    initial_probabilities: (L,) probabilities of the first command u_1.
    mode_filter: builds the mode-matched filter (default: the EKF); it must accept batched
        (B, n, n) priors in ``initial_state``.
    """

    name = "imm"

    def __init__(
        self,
        transition: LinearTransition,
        measurement: MeasurementModel,
        levels: np.ndarray,
        mode_transition: np.ndarray,
        initial_probabilities: np.ndarray,
        *,
        mode_filter: ModeFilterFactory | None = None,
    ) -> None:
        if transition.G is None:
            raise InputError("transition.G", None, "a command gain (the known-command transition)")
        levels, Pi, mu0 = validate_command_chain(
            levels, mode_transition, initial_probabilities, transition.G.shape[1]
        )
        self.transition = transition
        self.measurement = measurement
        self.levels = levels
        self.mode_transition = Pi
        self.initial_probabilities = mu0
        self.mode_filter = (mode_filter or _default_mode_filter)(transition, measurement)

    @classmethod
    def from_markov_command(
        cls,
        transition: LinearTransition,
        measurement: MeasurementModel,
        command: Any,
        *,
        mode_filter: ModeFilterFactory | None = None,
    ) -> InteractingMultipleModel:
        """IMM over the levels of a :class:`~ugvnet.mobility.gauss_markov.MarkovCommand`."""
        return cls(
            transition,
            measurement,
            command.levels,
            command.transition,
            command.initial,
            mode_filter=mode_filter,
        )

    @property
    def n_modes(self) -> int:
        return int(self.levels.shape[0])

    def initial_state(self, x0: np.ndarray, P0: np.ndarray, batch: int) -> IMMState:
        x, P = validate_prior(x0, P0, self.transition.dim, batch)
        L = self.n_modes
        mu = np.broadcast_to(self.initial_probabilities, (batch, L)).copy()
        xs = np.repeat(x[:, None], L, axis=1)
        Ps = np.repeat(P[:, None], L, axis=1)
        return IMMState(mu, xs, Ps, first=True)

    def step(
        self, state: IMMState, z: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[IMMState, StepOutput]:
        z = np.asarray(z, dtype=float)
        B, L = state.mu.shape
        n = state.x.shape[-1]
        m = z.shape[-1]
        # 1. mixing
        if state.first:
            c = np.broadcast_to(self.initial_probabilities, (B, L))
            x_mix, P_mix = state.x, state.P
        else:
            joint = state.mu[:, :, None] * self.mode_transition  # (B, i, j)
            c = joint.sum(axis=1)
            cond = joint / np.maximum(c[:, None, :], np.finfo(float).tiny)
            x_mix, P_mix = mix_moments(cond, state.x, state.P)
        # 2. all B·L mode-matched filters as one batch (row b*L + j is problem b, mode j)
        flt = self.mode_filter
        fstate = flt.initial_state(x_mix.reshape(B * L, n), P_mix.reshape(B * L, n, n), B * L)
        z_rep = np.repeat(z, L, axis=0)
        u_rep = np.tile(self.levels, (B, 1))
        _, out = flt.step(fstate, z_rep, u_rep)
        x_post = out.x_post.reshape(B, L, n)
        P_post = out.P_post.reshape(B, L, n, n)
        x_pri = out.x_prior.reshape(B, L, n)
        P_pri = out.P_prior.reshape(B, L, n, n)
        nu = out.innovation.reshape(B, L, m)
        S = out.S.reshape(B, L, m, m)
        # 3. mode probabilities (log domain)
        log_lik = gaussian_log_likelihood(nu, S)  # (B, L)
        log_mu = np.log(np.maximum(c, np.finfo(float).tiny)) + log_lik
        log_mu -= log_mu.max(axis=1, keepdims=True)
        mu = np.exp(log_mu)
        mu /= mu.sum(axis=1, keepdims=True)
        # 4. combination
        x_c, P_c = mix_moments(mu[:, :, None], x_post, P_post)
        x_p, P_p = mix_moments(c[:, :, None], x_pri, P_pri)
        z_hat_modes = np.where(np.isnan(nu), self.measurement.h(x_pri), z[:, None, :] - nu)
        _, S_c = mix_moments(c[:, :, None], z_hat_modes, S)
        z_hat = np.einsum("bj,bjm->bm", c, z_hat_modes)
        result = StepOutput(x_p[:, 0], P_p[:, 0], x_c[:, 0], P_c[:, 0], z - z_hat, S_c[:, 0])
        return IMMState(mu, x_post, P_post), result

    def run_with_modes(
        self, z: np.ndarray, x0: np.ndarray, P0: np.ndarray
    ) -> tuple[Any, np.ndarray]:
        """Like :meth:`run`, also returning the posterior mode probabilities (R, K, L)."""
        z = np.asarray(z, dtype=float)
        R, K = z.shape[:2]
        state = self.initial_state(x0, P0, R)
        steps, mus = [], []
        for k in range(K):
            state, out = self.step(state, z[:, k])
            steps.append(out)
            mus.append(state.mu)
        x0b = np.broadcast_to(np.asarray(x0, dtype=float), (R, np.shape(x0)[-1])).copy()
        return FilterResult.stack(steps, x0b, np.asarray(P0, dtype=float)), np.stack(mus, 1)


def make_imm(
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions,
) -> InteractingMultipleModel:
    """Registry factory: the modes come from ``options.known_transition`` and the command
    chain (``command_levels``, ``command_transition``, ``command_initial``); the
    ``transition`` argument (possibly with the command folded into the noise) is not used."""
    known, levels, Pi, mu0 = require_command_chain(options, "imm")
    return InteractingMultipleModel(known, measurement, levels, Pi, mu0)


#: Deterministic, each realization filtered on its own: a subset of realizations gives
#: those realizations' results (registry.batch_invariant; the chunked summary study).
make_imm.batch_invariant = True  # type: ignore[attr-defined]
