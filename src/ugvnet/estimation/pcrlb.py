r"""Posterior Cramér-Rao lower bound for a linear-Gaussian transition and nonlinear
measurements (paper §3.4; Tichavský et al. 1998, Ristic et al. 2004).

For x_{k+1} = F x_k + (known input) + w_k, w_k ~ N(0, Q), and z_k = h(x_k) + v_k,
v_k ~ N(0, R), the filtering information matrix obeys

.. math::
    J_{k+1} = \left(Q + F J_k^{-1} F^T\right)^{-1}
              + \mathbb E\!\left[H_{k+1}^T \bar M H_{k+1}\right],\qquad J_0 = P(0|0)^{-1},

with :math:`H_{k+1}` the Jacobian of h at the *true* state x_{k+1}; the expectation is the
average over the R simulated true trajectories. This is Tichavský's
D22 - D21 (J + D11)^-1 D12 rewritten with the matrix-inversion lemma, which never inverts Q:
it needs Q + F J^-1 F^T to be invertible, which holds when J is (positive definite J_k^-1
plus a PSD Q), so it works with the rank-2 Q of the Gauss-Markov model.

Missed measurements. With each component missing independently with probability p (as the
sensor draws them), the information of one step is H^T M_o H with M_o the inverse of R over
the observed components embedded in zeros; it is linear in M_o, so its expectation is
H^T M̄ H with :math:`\bar M = \mathbb E[M_o]` over the 2^m patterns. For a diagonal R this is
(1 - p) R^-1: the expected information scales by 1 - p_miss.

The bound is on the MSE of any estimator of x_k given z_1..z_k (and the known inputs). When
the true process has extra, non-Gaussian noise the filter does not know about (the unknown
Markov command), the bound computed with the known-command Q is still a valid lower bound:
knowing the command cannot increase the MSE. Speed clipping and area reflection are ignored.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ugvnet.errors import require
from ugvnet.estimation.base import MeasurementModel


@dataclass(frozen=True)
class Pcrlb:
    """Bounds at the measurement times (k+1) T, k = 0..K-1.

    information: J_{k+1} (K, n, n). filtered: J_{k+1}^-1, bound on the covariance of
    x(k+1|k+1) (K, n, n). predicted: Q + F J_k^-1 F^T, bound on the covariance of x(k+1|k)
    (K, n, n).
    """

    information: np.ndarray
    filtered: np.ndarray
    predicted: np.ndarray

    def std(self, which: str = "filtered") -> np.ndarray:
        """sqrt of the diagonal, (K, n)."""
        bound = self.filtered if which == "filtered" else self.predicted
        return np.sqrt(np.diagonal(bound, axis1=-2, axis2=-1))


def expected_inverse_noise(R: np.ndarray, p_miss: float) -> np.ndarray:
    """M̄ = E[inverse of R over the observed components, embedded in zeros], (m, m).

    Each component is missing independently with probability ``p_miss``.
    """
    R = np.asarray(R, dtype=float)
    m = R.shape[0]
    require(0.0 <= p_miss < 1.0, "p_miss", p_miss, "a probability in [0, 1)")
    if p_miss == 0.0:
        return np.linalg.inv(R)
    if np.count_nonzero(R - np.diag(np.diagonal(R))) == 0:
        return (1.0 - p_miss) * np.diag(1.0 / np.diagonal(R))
    require(m <= 16, "measurement.dim", m, "<= 16 components with a non-diagonal R and p_miss")
    M = np.zeros((m, m))
    for pattern in itertools.product((False, True), repeat=m):
        obs = np.array(pattern)
        k = int(obs.sum())
        if k == 0:
            continue
        prob = (1.0 - p_miss) ** k * p_miss ** (m - k)
        idx = np.flatnonzero(obs)
        M[np.ix_(idx, idx)] += prob * np.linalg.inv(R[np.ix_(idx, idx)])
    return M


def information_sum(
    measurement: MeasurementModel, true_states: np.ndarray, p_miss: float = 0.0
) -> np.ndarray:
    """sum over the R trajectories of H_k^T M̄ H_k, H_k the Jacobian at the true state
    x_k; true_states (R, K, n) -> (K, n, n). Additive over realizations, so the streaming
    study adds it up chunk by chunk; divided by R it is the expectation of the recursion."""
    X = np.asarray(true_states, dtype=float)
    require(X.ndim == 3, "true_states", X.shape, "shape (R, K, n)")
    M = expected_inverse_noise(measurement.noise_cov, p_miss)
    K, n = X.shape[1:]
    out = np.empty((K, n, n))
    R_runs, m = X.shape[0], M.shape[0]
    for k in range(K):  # one step at a time: (R, m, n) Jacobians, never (R, K, m, n)
        H = measurement.jacobian(X[:, k])
        # sum_r H_r^T (M H_r) as one (n, R m) x (R m, n) product
        out[k] = H.reshape(R_runs * m, n).T @ (M @ H).reshape(R_runs * m, n)
    return out


def pcrlb_recursion(
    F: np.ndarray, Q: np.ndarray, expected_information: np.ndarray, P0: np.ndarray
) -> Pcrlb:
    """The bound from E[H_k^T M̄ H_k] (K, n, n) (:func:`information_sum` / R)."""
    F = np.asarray(F, dtype=float)
    Q = np.asarray(Q, dtype=float)
    K, n = expected_information.shape[:2]
    J = np.linalg.inv(np.asarray(P0, dtype=float))
    info = np.empty((K, n, n))
    filt = np.empty((K, n, n))
    pred = np.empty((K, n, n))
    for k in range(K):
        P_pred = Q + F @ np.linalg.solve(J, F.T)
        P_pred = 0.5 * (P_pred + P_pred.T)
        J = np.linalg.inv(P_pred) + expected_information[k]
        J = 0.5 * (J + J.T)
        info[k] = J
        pred[k] = P_pred
        inv = np.linalg.inv(J)
        filt[k] = 0.5 * (inv + inv.T)
    return Pcrlb(information=info, filtered=filt, predicted=pred)


def pcrlb(
    F: np.ndarray,
    Q: np.ndarray,
    measurement: MeasurementModel,
    true_states: np.ndarray,
    P0: np.ndarray,
    p_miss: float = 0.0,
) -> Pcrlb:
    """Run the PCRLB recursion along R true trajectories.

    Parameters
    ----------
    F, Q: transition matrix and process-noise covariance (n, n) (Q may be singular).
    measurement: model with ``jacobian`` (..., n) -> (..., m, n) and ``noise_cov`` (m, m).
    true_states: true states at the measurement times, (R, K, n) (``states[:, 1:]`` of a
        simulation that starts at x_0).
    P0: P(0|0), positive definite (n, n).
    p_miss: probability that a measurement component is missing.
    """
    X = np.asarray(true_states, dtype=float)
    require(X.ndim == 3, "true_states", X.shape, "shape (R, K, n)")
    expected = information_sum(measurement, X, p_miss) / X.shape[0]
    return pcrlb_recursion(F, Q, expected, P0)
