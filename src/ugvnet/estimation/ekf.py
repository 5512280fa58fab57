r"""Extended Kalman filter, batched over B independent problems (paper §3.3, Eq. 4-6).

Model: a linear transition (Eq. 1, see :mod:`ugvnet.estimation.models`) and a nonlinear
measurement z = h(x) + v, v ~ N(0, R) (Eq. 4; the RSSI model of Eq. 5).

Predict (F = A(T, alpha), G = B_u(T) with a known command; offset = B_u mu_u otherwise):

.. math::
    \hat x_{k|k-1} = F \hat x_{k-1|k-1} + G u_k + \text{offset},\qquad
    P_{k|k-1} = F P_{k-1|k-1} F^T + Q

Linearise at the prediction (Eq. 6), :math:`H_k = \partial h/\partial x|_{\hat x_{k|k-1}}`,
and update with the innovation :math:`\nu_k = z_k - h(\hat x_{k|k-1})`:

.. math::
    S_k = H_k P_{k|k-1} H_k^T + R,\qquad K_k = P_{k|k-1} H_k^T S_k^{-1},\\
    \hat x_{k|k} = \hat x_{k|k-1} + K_k \nu_k,\\
    P_{k|k} = (I - K_k H_k) P_{k|k-1} (I - K_k H_k)^T + K_k R K_k^T \quad\text{(Joseph form)}

With the paper's numbers (§5.1): T = 0.5 s, alpha = 0.6, sigma_w = 0.5 m/s^2, eta = 3,
z0 = 90 dB, sigma_v = 4 dB (R = 16 I dB^2), x(0|0) of Eq. 9 and P(0|0) of Eq. 10.

Missing measurements. A component that is NaN is skipped, exactly: its row of H and its
innovation are set to zero, and in S its row and column are replaced by R_ii on the
diagonal (zero elsewhere). Then the masked S is block diagonal (observed block S_oo, a
positive constant on the missing diagonal), the gain columns of the missing components are
exactly zero (so K R K^T = K_o R_oo K_o^T), and the update equals the update with only the
observed components, for every batch member at once (no Python branch per member). The reported
innovation keeps NaN at missing components, and the reported S is the full S_k (for all
components), as :class:`~ugvnet.estimation.base.StepOutput` specifies.

Batched, two exact update paths, chosen at every step:

- reduced (:func:`_reduced_update_batch_last`), when R is diagonal with positive variances
  and the Jacobian has at most two non-zero columns over the batch (the RSSI sensor sees
  only the positions x and y): the information form with W = R^-1 (W_ii = 0 for a missing
  component: an infinite variance, which skips it exactly), closed-form 2 x 2 inverses and
  Cholesky factors, and the Joseph form written as a rank-2 correction of P. No m x m
  matrix is factorised; only S itself (an output) is formed. A model that declares its two
  columns (:class:`~ugvnet.estimation.base.ColumnJacobianModel`, as the RSSI sensor does)
  hands over h and those columns, batch last, from one pass over its station offsets;
  for any other model the filter builds the (B, m, n) Jacobian and finds its columns;
- general (:func:`kalman_update`), for any other measurement model: the masked m x m
  solve described above (:func:`kalman_gain`, :func:`solve_spd`).

:class:`ExtendedKalmanFilter` keeps the batch axis last internally ((n, B), (n, n, B)), so
every operation of the reduced path is on contiguous length-B rows, F P F^T is two BLAS
products over the whole batch (no transposed copy), and the big temporaries live in
scratch arrays reused from step to step. :meth:`ExtendedKalmanFilter.run` writes each
step's results in place into time-major storage and returns (R, K, ...) views of it; it
loops over time only. The covariances P(k|k-1), P(k|k) and S are exactly symmetric (bit for
bit), and on the reduced path a run on one realization reproduces that realization of a
batched run bit for bit (no batch-size-dependent kernels: see :func:`_columns_times_rows`,
:func:`_sum_components`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ugvnet.errors import require
from ugvnet.estimation.base import (
    ColumnJacobianModel,
    Estimator,
    FilterResult,
    LinearTransition,
    MeasurementModel,
    StepOutput,
)

if TYPE_CHECKING:
    from ugvnet.estimation.registry import EstimatorOptions


@dataclass
class GaussianState:
    """Moments of a batch of Gaussian estimates: mean (B, n), covariance (B, n, n)."""

    x: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class BatchLastStep:
    """Step ``k`` of :meth:`ExtendedKalmanFilter.steps`, the batch axis last: x_prior,
    x_post (n, B); P_prior, P_post (n, n, B); innovation (m, B), NaN where missing; S
    (m, m, B). Views of reused buffers: valid until the next step."""

    k: int
    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    innovation: np.ndarray
    S: np.ndarray | None


def _sym(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def broadcast_initial(x0: np.ndarray, P0: np.ndarray, batch: int, n: int) -> GaussianState:
    """x(0|0) (n,) or (B, n) and P(0|0) (n, n) or (B, n, n) as a (B, ...) GaussianState."""
    x = np.broadcast_to(np.asarray(x0, dtype=float), (batch, n)).copy()
    P = np.broadcast_to(np.asarray(P0, dtype=float), (batch, n, n)).copy()
    return GaussianState(x=x, P=P)


def solve_spd(S: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Solve S X = Y for symmetric positive definite S (B, m, m) and Y (B, m, k).

    Cholesky factorisation and the two triangular solves, vectorised over the batch with the
    batch axis last (every operation works on contiguous length-B vectors) and a Python
    loop over the m rows only. For the small m of a tracking filter this is several times
    faster than ``np.linalg.solve`` on stacked matrices, which calls LAPACK once per
    matrix. Only the lower triangle of S is read.
    """
    L = np.moveaxis(S, 0, -1).copy()  # (m, m, B), overwritten by the factor (never a view)
    Z = np.moveaxis(Y, 0, -1).copy()  # (m, k, B), overwritten by the solution
    m = L.shape[0]
    inv_d = np.empty((m, L.shape[2]))
    for j in range(m):  # right-looking Cholesky fused with the forward substitution
        inv_d[j] = 1.0 / np.sqrt(L[j, j])
        col = L[j + 1 :, j] * inv_d[j]
        L[j + 1 :, j] = col
        L[j + 1 :, j + 1 :] -= col[:, None, :] * col[None, :, :]
        Z[j] *= inv_d[j]
        Z[j + 1 :] -= col[:, None, :] * Z[j][None]
    for i in range(m - 1, -1, -1):  # back substitution with L^T
        Z[i] *= inv_d[i]
        if i:
            Z[:i] -= L[i, :i][:, None, :] * Z[i][None]
    return np.moveaxis(Z, -1, 0)


def _t(A: np.ndarray) -> np.ndarray:
    """Contiguous transpose of the last two axes (stacked matmul is slow on strided views)."""
    return np.ascontiguousarray(np.swapaxes(A, -1, -2))


def _is_diagonal(R: np.ndarray) -> bool:
    return not np.any(R[~np.eye(R.shape[0], dtype=bool)])


def kalman_gain(
    P: np.ndarray, H: np.ndarray, R: np.ndarray, observed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Gain K = P H_o^T S_oo^-1 embedded with zero columns for missing components, and the
    full innovation covariance S = H P H^T + R.

    P (B, n, n) symmetric, H (B, m, n), R (m, m), observed (B, m) bool. Returns K (B, n, m)
    and S (B, m, m). Two exact paths:

    - general: solve the masked S (see module docstring) with :func:`solve_spd`;
    - low rank, used when R is diagonal and H has columns that are zero for the whole batch
      (an RSSI or range sensor sees only the r = 2 position states of 6): with H_r the
      non-zero columns, W = R^-1 on the observed components (0 elsewhere) and
      G = H_r^T W H_r, the push-through identity gives
      K = P[:, r] (P_rr^-1 + G)^-1 H_r^T W ... written as
      K = P[:, r] P_rr^-1 (P_rr^-1 + G)^-1 H_r^T W, i.e. three r x r SPD solves instead
      of one m x m solve.
    """
    B, m, n = H.shape
    cols = np.flatnonzero(np.any(H != 0.0, axis=(0, 1)))
    r = cols.size
    if _is_diagonal(R) and 0 < r < m:
        Hr = np.ascontiguousarray(H[:, :, cols])  # (B, m, r)
        Prr = np.ascontiguousarray(P[:, cols[:, None], cols])  # (B, r, r)
        S = _sym((Hr @ Prr) @ _t(Hr) + R)
        w = np.where(observed, 1.0 / np.diagonal(R), 0.0)  # (B, m)
        HtW = _t(Hr * w[:, :, None])  # (B, r, m) = H_r^T W
        C = solve_spd(Prr, np.broadcast_to(np.eye(r), (B, r, r))) + HtW @ Hr
        Kr = solve_spd(Prr, solve_spd(_sym(C), HtW))  # (B, r, m) = P_rr^-1 C^-1 H_r^T W
        return np.ascontiguousarray(P[:, :, cols]) @ Kr, S
    HP = H @ P  # (B, m, n) = (P H^T)^T, P symmetric
    S = _sym(HP @ _t(H) + R)
    if observed.all():
        return _t(solve_spd(S, HP)), S
    # Exact skipping: zero rows/columns of the missing components and a positive diagonal
    # in their place, so the masked S is block diagonal and invertible.
    both = observed[:, :, None] & observed[:, None, :]
    miss_diag = np.where(observed, 0.0, np.diagonal(R))  # (B, m)
    Sm = np.where(both, S, 0.0) + miss_diag[:, :, None] * np.eye(m)
    # K^T = Sm^-1 (H P) with the missing rows of H P zeroed.
    return _t(solve_spd(Sm, HP * observed[:, :, None])), S


def kalman_update(
    x_prior: np.ndarray,
    P_prior: np.ndarray,
    z: np.ndarray,
    z_pred: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One batched (linearised) Kalman measurement update with missing components skipped.

    Parameters
    ----------
    x_prior: (B, n). P_prior: (B, n, n), symmetric. z: (B, m), NaN where missing. z_pred:
    h(x_prior), (B, m). H: Jacobian at x_prior, (B, m, n). R: measurement-noise covariance
    (m, m).

    Returns
    -------
    x_post (B, n), P_post (B, n, n) (Joseph form, symmetrised), innovation (B, m) with NaN
    at missing components, S (B, m, m) the innovation covariance of all components.
    """
    B, m, n = H.shape
    innovation = z - z_pred
    observed = np.isfinite(innovation)
    P_prior = np.ascontiguousarray(P_prior)
    H = np.ascontiguousarray(H)
    K, S = kalman_gain(P_prior, H, R, observed)  # missing columns of K are exactly 0
    nu = np.where(observed, innovation, 0.0)
    x_post = x_prior + (K @ nu[:, :, None])[:, :, 0]
    # Zero gain columns make K H = K H_o and K R K^T = K_o R_oo K_o^T: no masking needed.
    IKH = np.eye(n) - K @ H
    KR = (K.reshape(B * n, m) @ R).reshape(B, n, m)
    P_post = (IKH @ P_prior) @ _t(IKH) + KR @ _t(K)
    return x_post, _sym(P_post), innovation, S


def _reduced_columns(H: np.ndarray) -> np.ndarray | None:
    """The two state columns of the reduced update, or None when it does not apply.

    The reduced update (which also needs a diagonal R with positive variances, checked
    once by the filter) needs a Jacobian H (B, m, n) whose non-zero columns, over the whole
    batch, are at most two (an RSSI or range sensor sees only the x and y positions).
    Fewer than two non-zero columns are padded with zero columns, for which the reduced
    formulas stay exact.
    """
    B, m, n = H.shape
    if n < 2:
        return None
    # Column sums of |H| as one matrix-vector product (a reduction over the long axis
    # with a short inner axis is slow); a sum of magnitudes is 0 only if all terms are.
    cols = np.flatnonzero(np.ones(B * m) @ np.abs(H.reshape(B * m, n)))
    if cols.size > 2:
        return None
    if cols.size < 2:
        spare = [c for c in range(n) if c not in cols]
        cols = np.sort(np.concatenate([cols, spare[: 2 - cols.size]]).astype(int))
    return cols


def _sum_components(A: np.ndarray) -> np.ndarray:
    """Sum of the rows of A (m, B), row after row, for every B.

    For B > 1 that is what ``A.sum(axis=0)`` does; for B = 1 NumPy would sum the m values
    pairwise (m >= 8), which differs in the last bits from the batched run. (einsum and
    BLAS also pick batch-size-dependent kernels.)
    """
    if A.shape[1] > 1:
        return A.sum(axis=0)
    out = A[0].copy()
    for row in A[1:]:
        out += row
    return out


def _reduced_update_batch_last(
    x: np.ndarray,
    P: np.ndarray,
    nu: np.ndarray,
    w: np.ndarray,
    Hr: np.ndarray,
    R_diag: np.ndarray,
    cols: np.ndarray,
    P_out: np.ndarray,
    S_out: np.ndarray | None,
    work_nn: np.ndarray,
    work_mm: np.ndarray,
) -> np.ndarray:
    r"""Kalman update for a Jacobian with two non-zero columns c and a diagonal R, with the
    batch axis last (every operation is on contiguous length-B rows).

    x (n, B), P (n, n, B) symmetric, nu (m, B) innovation with 0 at missing components,
    w (m, B) (or (m, 1) when nothing is missing) = 1/R_ii at observed components and 0 at
    missing ones (an infinite variance: exact skipping), Hr (2, m, B) the two Jacobian
    columns, R_diag (m,). Writes the posterior covariance to ``P_out`` (n, n, B) and the
    innovation covariance of all components to ``S_out`` (m, m, B); returns the posterior
    mean (n, B). ``work_nn`` (n, n, B) and ``work_mm`` (m, m, B) are scratch arrays for the
    big temporaries.

    With P_c = P[:, c] (n x 2), P_cc its 2 x 2 block, G = H_r^T W H_r and D = (I + G P_cc)^-1
    (closed-form 2 x 2 inverses; I + G P_cc is invertible since its eigenvalues are >= 1):

    .. math::
        K = P_c D H_r^T W,\qquad \hat x^+ = \hat x + P_c D H_r^T W \nu,\\
        P^+ = P - P_c \hat C P_c^T,\quad
        \hat C = D G + G D^T - D E D^T,\quad E = G P_{cc} G + G .

    This is the Joseph form (I - K H) P (I - K H)^T + K R K^T expanded with K H P = P_c D G
    P_c^T and K S K^T = P_c D E D^T P_c^T (W R W = W); like the Joseph form, it is
    insensitive to first-order errors in D (D E = G). It equals the m x m update of
    :func:`kalman_update` (the push-through identity K = P H^T S^-1 with the Woodbury form
    of S^-1) without forming or factorising any m x m matrix.
    """
    c0, c1 = int(cols[0]), int(cols[1])
    n, B = x.shape
    m = nu.shape[0]
    hx, hy = Hr[0], Hr[1]
    WH = w * Hr  # (2, m, B) = (H_r^T W) with the batch last
    # G = H_r^T W H_r and y = H_r^T W nu, summed over the m components in a fixed order.
    g00 = _sum_components(WH[0] * hx)
    g01 = _sum_components(WH[0] * hy)
    g11 = _sum_components(WH[1] * hy)
    y0, y1 = _sum_components(WH[0] * nu), _sum_components(WH[1] * nu)
    a, b = P[:, c0], P[:, c1]  # (n, B): the columns c of the symmetric P, as rows
    p00, p01, p11 = a[c0], a[c1], b[c1]
    # G P_cc and D = (I + G P_cc)^-1
    q00 = g00 * p00 + g01 * p01
    q01 = g00 * p01 + g01 * p11
    q10 = g01 * p00 + g11 * p01
    q11 = g01 * p01 + g11 * p11
    inv_det = 1.0 / ((1.0 + q00) * (1.0 + q11) - q01 * q10)
    d00, d01 = (1.0 + q11) * inv_det, -q01 * inv_det
    d10, d11 = -q10 * inv_det, (1.0 + q00) * inv_det
    # E = G P_cc G + G (symmetric)
    e00 = q00 * g00 + q01 * g01 + g00
    e01 = q00 * g01 + q01 * g11 + g01
    e11 = q10 * g01 + q11 * g11 + g11
    # DG, and D E D^T = (D E) D^T
    f00, f01 = d00 * g00 + d01 * g01, d00 * g01 + d01 * g11
    f10, f11 = d10 * g00 + d11 * g01, d10 * g01 + d11 * g11
    de00, de01 = d00 * e00 + d01 * e01, d00 * e01 + d01 * e11
    de10, de11 = d10 * e00 + d11 * e01, d10 * e01 + d11 * e11
    c00 = 2.0 * f00 - (de00 * d00 + de01 * d01)
    c01 = f01 + f10 - (de00 * d10 + de01 * d11)
    c11 = 2.0 * f11 - (de10 * d10 + de11 * d11)
    x_post = x + a * (d00 * y0 + d01 * y1) + b * (d10 * y0 + d11 * y1)
    # P_c C P_c^T = w0 w0^T + w1 w1^T with [w0 w1] = P_c L, L L^T = C (closed-form 2 x 2
    # Cholesky; C = D G is positive semidefinite, so a negative pivot is round-off and is
    # clipped to 0): P - w0 w0^T - w1 w1^T is exactly symmetric.
    k00 = np.sqrt(np.maximum(c00, 0.0))
    k10 = np.divide(c01, k00, out=np.zeros_like(c01), where=k00 > 0.0)
    k11 = np.sqrt(np.maximum(c11 - k10 * k10, 0.0))
    w0 = k00 * a + k10 * b
    w1 = k11 * b
    np.multiply(w0[:, None], w0[None], out=work_nn)
    np.subtract(P, work_nn, out=P_out)
    np.multiply(w1[:, None], w1[None], out=work_nn)
    P_out -= work_nn
    if S_out is None:
        return x_post
    # S = H_r P_cc H_r^T + R = V V^T + R with V = H_r L, L L^T = P_cc (closed-form 2 x 2
    # Cholesky, a zero block allowed): a sum of outer products v v^T, exactly symmetric.
    l00 = np.sqrt(np.maximum(p00, 0.0))
    l10 = np.divide(p01, l00, out=np.zeros_like(p01), where=l00 > 0.0)
    l11 = np.sqrt(np.maximum(p11 - l10 * l10, 0.0))
    v0 = l00 * hx + l10 * hy
    v1 = l11 * hy
    np.multiply(v0[:, None], v0[None], out=S_out)
    np.multiply(v1[:, None], v1[None], out=work_mm)
    S_out += work_mm
    S_out.reshape(m * m, B)[:: m + 1] += R_diag[:, None]
    return x_post


def _columns_times_rows(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M (p, q) times batch-last vectors v (q, B) -> (p, B), one BLAS product.

    A single column (B = 1) is duplicated first: BLAS takes a matrix-vector kernel for it,
    whose last bits differ from the matrix-matrix kernel used for B > 1, and a
    per-realization run must reproduce the batched one.
    """
    if v.shape[1] == 1:
        return (M @ np.repeat(v, 2, axis=1))[:, :1]
    return M @ v


def _to_batch_last(A: np.ndarray) -> np.ndarray:
    """(B, ...) -> contiguous (..., B)."""
    return np.ascontiguousarray(np.moveaxis(A, 0, -1))


def _to_batch_first(A: np.ndarray) -> np.ndarray:
    """(..., B) -> contiguous (B, ...)."""
    return np.ascontiguousarray(np.moveaxis(A, -1, 0))


class ExtendedKalmanFilter(Estimator):
    """The EKF of the module docstring, batched over B problems.

    Parameters
    ----------
    transition:
        Linear transition (F, Q, optional G and offset); see
        :func:`ugvnet.estimation.models.gauss_markov_transition`.
    measurement:
        Measurement model with ``h``, analytic ``jacobian`` and ``noise_cov`` (e.g.
        :class:`ugvnet.sensing.rssi.RssiSensor`); a linear model makes this the Kalman filter.

    Two exact update paths, chosen at every step: the reduced update of
    :func:`_reduced_update_batch_last` when R is diagonal and the Jacobian has at most two
    non-zero columns over the batch (the RSSI sensor: positions x and y; a
    :class:`~ugvnet.estimation.base.ColumnJacobianModel` gives them directly), and the
    general :func:`kalman_update` otherwise. Internally the batch axis is last (contiguous rows of
    length B); :meth:`run` writes every step straight into preallocated result arrays.
    A filter object holds scratch arrays between steps: use one object per thread.
    """

    name = "ekf"

    def __init__(self, transition: LinearTransition, measurement: MeasurementModel) -> None:
        n = transition.dim
        require(
            transition.Q.shape == (n, n), "transition.Q", transition.Q.shape, f"shape ({n}, {n})"
        )
        self.transition = transition
        self.measurement = measurement
        self._F = np.asarray(transition.F, dtype=float)
        self._F_half = 0.5 * self._F
        self._Q = np.asarray(transition.Q, dtype=float)
        self._G = None if transition.G is None else np.asarray(transition.G, dtype=float)
        self._offset = (
            None if transition.offset is None else np.asarray(transition.offset, dtype=float)
        )
        self._R = np.asarray(measurement.noise_cov, dtype=float)
        self._R_diag = np.diagonal(self._R).copy()
        # The reduced update needs W = R^-1: a diagonal R with positive variances.
        usable = _is_diagonal(self._R) and bool(np.all(self._R_diag > 0.0))
        self._R_inv_diag = 1.0 / self._R_diag if usable else None
        # A model that names its two non-zero Jacobian columns and evaluates h with them
        # (batch last) feeds the reduced update directly: no (B, m, n) Jacobian to build and
        # search for its non-zero columns at every step.
        self._columns_model: ColumnJacobianModel | None = None
        self._columns = np.zeros(0, dtype=int)
        if usable and isinstance(measurement, ColumnJacobianModel):
            cols = np.asarray(measurement.jacobian_columns, dtype=int)
            if cols.size == 2 and np.all((cols >= 0) & (cols < n)) and cols[0] != cols[1]:
                self._columns_model, self._columns = measurement, cols
        self._scratch_arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def initial_state(self, x0: np.ndarray, P0: np.ndarray, batch: int) -> GaussianState:
        """x(0|0) (n,) or (B, n) and P(0|0) (n, n) or (B, n, n) for ``batch`` problems."""
        return broadcast_initial(x0, P0, batch, self.transition.dim)

    def _scratch(self, n: int, batch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scratch arrays (n, n, B), (n, n, B), (m, m, B) for the big temporaries of a step.

        Kept between steps for the last batch size: a fresh array of this size is a fresh
        memory mapping whose pages are faulted in again at every step, which costs more than
        the arithmetic. Their contents never outlive one predict or update.
        """
        if self._scratch_arrays is None or self._scratch_arrays[0].shape != (n, n, batch):
            m = self._R.shape[0]
            self._scratch_arrays = (
                np.empty((n, n, batch)),
                np.empty((n, n, batch)),
                np.empty((m, m, batch)),
            )
        return self._scratch_arrays

    def _predict_batch_last(
        self, x: np.ndarray, P: np.ndarray, u: np.ndarray | None, P_out: np.ndarray
    ) -> np.ndarray:
        """Time update with the batch last: x (n, B), P (n, n, B) -> x (n, B); P(k|k-1)
        written to ``P_out``. F P F^T is two BLAS products over the whole batch, with no
        transposed copy: P F^T / 2 row by row (P[i] is an (n, B) matrix, and (P F^T)[i] =
        F P[i]), then F (P F^T / 2) as one 2-D product; then symmetrised exactly."""
        n, B = x.shape
        x_prior = _columns_times_rows(self._F, x)
        if self._G is not None and u is not None:
            x_prior += _columns_times_rows(self._G, np.asarray(u, float).T)
        if self._offset is not None:
            x_prior += self._offset[:, None]
        PF_t, FPF_t = self._scratch(n, B)[:2]
        if B == 1:  # a single column would take BLAS's matrix-vector kernel (other last bits)
            np.copyto(PF_t, (self._F_half @ np.repeat(P, 2, axis=2))[..., :1])
        else:
            np.matmul(self._F_half, P, out=PF_t)  # [i, k] = (P F^T)_ik / 2 (halving is exact)
        # [l, k] = (F P F^T)_lk / 2, so P_out = half + half^T + Q
        np.matmul(self._F, PF_t.reshape(n, n * B), out=FPF_t.reshape(n, n * B))
        np.add(FPF_t, FPF_t.transpose(1, 0, 2), out=P_out)
        P_out += self._Q[:, :, None]
        return x_prior

    def _reduced_step(
        self,
        x_prior: np.ndarray,
        P_prior: np.ndarray,
        innovation: np.ndarray,
        Hr: np.ndarray,
        r_inv_diag: np.ndarray,
        cols: np.ndarray,
        P_post: np.ndarray,
        S: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reduced update of a predicted x (n, B), P (n, n, B) with the innovation
        (m, B) (NaN where missing) and the Jacobian's columns ``cols`` Hr (2, m, B)."""
        observed = np.isfinite(innovation)
        if observed.all():  # no masking needed: the same values without two passes
            nu, w = innovation, r_inv_diag[:, None]
        else:
            nu = np.where(observed, innovation, 0.0)
            w = np.where(observed, r_inv_diag[:, None], 0.0)
        work_nn, _, work_mm = self._scratch(x_prior.shape[0], x_prior.shape[1])
        x_post = _reduced_update_batch_last(
            x_prior, P_prior, nu, w, Hr, self._R_diag, cols, P_post, S, work_nn, work_mm
        )
        return x_prior, x_post, innovation

    def _step_batch_last(
        self,
        x: np.ndarray,
        P: np.ndarray,
        z: np.ndarray,
        u: np.ndarray | None,
        P_prior: np.ndarray,
        P_post: np.ndarray,
        S: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predict and update with the batch last: x (n, B), P (n, n, B), z (B, m).

        Writes P(k|k-1), P(k|k) (n, n, B) and S (m, m, B) into the given arrays; returns
        x(k|k-1), x(k|k) (n, B) and the innovation (m, B) (NaN where missing). With S None
        the reduced update does not form S (the recursion does not need it).
        """
        x_prior = self._predict_batch_last(x, P, u, P_prior)
        z = np.asarray(z, dtype=float)
        r_inv_diag = self._R_inv_diag
        if self._columns_model is not None and r_inv_diag is not None:
            z_pred, Hr = self._columns_model.h_and_jacobian_columns(x_prior)  # (m, B), (2, m, B)
            innovation = np.subtract(z.T, z_pred, out=np.empty_like(z_pred))  # (m, B)
            return self._reduced_step(
                x_prior, P_prior, innovation, Hr, r_inv_diag, self._columns, P_post, S
            )
        x_rows = x_prior.T  # (B, n) view for the measurement model
        H = self.measurement.jacobian(x_rows)  # (B, m, n)
        z_pred = self.measurement.h(x_rows)  # (B, m)
        innovation = np.ascontiguousarray((z - z_pred).T)  # (m, B)
        cols = None if r_inv_diag is None else _reduced_columns(H)
        if cols is not None and r_inv_diag is not None:
            Hr = np.stack([H[:, :, c].T for c in cols])  # (2, m, B), contiguous
            return self._reduced_step(x_prior, P_prior, innovation, Hr, r_inv_diag, cols, P_post, S)
        xb, Pb, _, Sb = kalman_update(
            _to_batch_first(x_prior),
            _to_batch_first(P_prior),
            z,
            z_pred,
            H,
            self._R,
        )
        P_post[...] = np.moveaxis(Pb, 0, -1)
        if S is not None:
            S[...] = np.moveaxis(Sb, 0, -1)
        return x_prior, _to_batch_last(xb), innovation

    def step(
        self, state: GaussianState, z: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[GaussianState, StepOutput]:
        """Predict with command ``u`` (B, c) (or None), update with ``z`` (B, m) (NaN: missing)."""
        x, P = _to_batch_last(np.asarray(state.x, dtype=float)), _to_batch_last(state.P)
        n, B = x.shape
        m = self._R.shape[0]
        P_prior, P_post, S = np.empty((n, n, B)), np.empty((n, n, B)), np.empty((m, m, B))
        x_prior, x_post, innovation = self._step_batch_last(x, P, z, u, P_prior, P_post, S)
        out = StepOutput(
            x_prior=_to_batch_first(x_prior),
            P_prior=_to_batch_first(P_prior),
            x_post=_to_batch_first(x_post),
            P_post=_to_batch_first(P_post),
            innovation=_to_batch_first(innovation),
            S=_to_batch_first(S),
        )
        return GaussianState(x=out.x_post, P=out.P_post), out

    def steps(
        self,
        z: np.ndarray,
        x0: np.ndarray,
        P0: np.ndarray,
        commands: np.ndarray | None = None,
        innovation_covariance: bool = True,
    ) -> Iterator[BatchLastStep]:
        """Filter measurements ``z`` (R, K, m) one step at a time, storing nothing.

        ``innovation_covariance=False`` leaves S out (``S`` is None in every step) where the
        reduced update applies: the recursion does not need it, and forming it is a fifth
        of a step's cost (a means-only filter, e.g. ``benchmarks/bench_ekf.py``).

        Yields one :class:`BatchLastStep` per step, k = 0..K-1, whose arrays are views of
        buffers reused from step to step (valid until the next step is requested; copy
        what must outlive it). The values are those of :meth:`run`, bit for bit; the memory
        is O(R (n^2 + m^2)) whatever K, and no storage is touched for the first time at
        every step (what makes :meth:`run`'s first call slow).
        """
        z = np.asarray(z, dtype=float)
        R, K, m = z.shape
        n = self.transition.dim
        state = self.initial_state(x0, P0, R)
        x, P = _to_batch_last(state.x), _to_batch_last(state.P)
        P_prior = np.empty((n, n, R))
        S = np.empty((m, m, R)) if innovation_covariance else None
        # P(k|k) is read by step k + 1 while that step writes its own: two buffers in turn.
        P_post = (np.empty((n, n, R)), np.empty((n, n, R)))
        for k in range(K):
            u = None if commands is None else commands[:, k]
            out = P_post[k % 2]
            xp, xf, nu = self._step_batch_last(x, P, z[:, k], u, P_prior, out, S)
            yield BatchLastStep(k, xp, P_prior, xf, out, nu, S)
            x, P = xf, out

    def run(
        self,
        z: np.ndarray,
        x0: np.ndarray,
        P0: np.ndarray,
        commands: np.ndarray | None = None,
    ) -> FilterResult:
        """Filter measurements ``z`` (R, K, m); ``commands`` (R, K, c) or None.

        Same values and shapes as :meth:`Estimator.run`: (R, K, ...) arrays, which here are
        views of time-major, batch-last storage (K, ..., R) (not C-contiguous; use
        ``np.ascontiguousarray`` where a C layout matters). The filter state stays
        batch-last between steps and each step writes its results in place.
        """
        z = np.asarray(z, dtype=float)
        R, K, m = z.shape
        n = self.transition.dim
        state = self.initial_state(x0, P0, R)
        x, P = _to_batch_last(state.x), _to_batch_last(state.P)
        # Results are stored time-major and batch-last, (K, ..., R): every step writes
        # contiguous blocks in place (no per-step copies, no stacking at the end).
        x_prior, x_post = np.empty((K, n, R)), np.empty((K, n, R))
        P_prior, P_post = np.empty((K, n, n, R)), np.empty((K, n, n, R))
        innovations, S = np.empty((K, m, R)), np.empty((K, m, m, R))
        for k in range(K):
            u = None if commands is None else commands[:, k]
            xp, xf, nu = self._step_batch_last(x, P, z[:, k], u, P_prior[k], P_post[k], S[k])
            x_prior[k], x_post[k], innovations[k] = xp, xf, nu
            x, P = x_post[k], P_post[k]

        def view(A: np.ndarray) -> np.ndarray:  # (K, ..., R) -> (R, K, ...)
            return np.moveaxis(np.moveaxis(A, -1, 0), 1, 1)

        return FilterResult(
            x_prior=view(x_prior),
            P_prior=view(P_prior),
            x_post=view(x_post),
            P_post=view(P_post),
            innovations=view(innovations),
            S=view(S),
            x0=np.broadcast_to(np.asarray(x0, dtype=float), (R, np.shape(x0)[-1])).copy(),
            P0=np.asarray(P0, dtype=float),
        )


def make_ekf(
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions,
) -> ExtendedKalmanFilter:
    """The ``ekf`` estimator's registry factory (deterministic: ``rng`` and ``options`` are
    not used)."""
    return ExtendedKalmanFilter(transition, measurement)


#: Deterministic, each realization filtered on its own: a subset of realizations gives
#: those realizations' results (registry.batch_invariant; the chunked summary study).
make_ekf.batch_invariant = True  # type: ignore[attr-defined]
