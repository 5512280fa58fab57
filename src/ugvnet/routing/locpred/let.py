r"""Predicted residual link lifetime (link expiration time, LET) from two kinematic estimates.

Two nodes with positions p_i, p_j and constant velocities v_i, v_j stay in range R while
:math:`\lVert \Delta p + \Delta v\, t \rVert \le R`, with :math:`\Delta p = p_j - p_i`,
:math:`\Delta v = v_j - v_i`. With :math:`a = \lVert\Delta v\rVert^2`,
:math:`b = \Delta p\cdot\Delta v`, :math:`c = \lVert\Delta p\rVert^2 - R^2 \le 0` the exit
time is the positive root of :math:`a t^2 + 2 b t + c = 0`:

.. math::  t_{\text{LET}} = \frac{-b + \sqrt{b^2 - a c}}{a}

(the classic closed form of Su, Lee and Gerla's mobility prediction). It is infinite when the
relative velocity is zero, and 0 when the nodes are already out of range.

Uncertainty (documented in docs/locpred.md). The estimates come with covariances; Hellos
carry a compact summary: sigma_p (m) and sigma_v (m/s), the square roots of the largest
eigenvalues of the 2x2 position and velocity blocks. The relative position at horizon t has a
standard deviation bounded by

.. math::  \sigma(t) \le \sigma_p + \sigma_v t,\quad
           \sigma_p = \sqrt{\sigma_{p,i}^2 + \sigma_{p,j}^2},\;
           \sigma_v = \sqrt{\sigma_{v,i}^2 + \sigma_{v,j}^2}

(independent estimates; sqrt(A^2 + B^2 t^2) <= A + B t). A link counts as alive only while
the predicted distance plus ``k_sigma`` standard deviations stays within R:
:math:`\lVert \Delta p + \Delta v t\rVert \le R - k\sigma_p - k\sigma_v t`. Squaring gives
another quadratic, :math:`(a - k^2\sigma_v^2) t^2 + 2(b + R' k\sigma_v) t + (|\Delta p|^2 -
R'^2) = 0` with :math:`R' = R - k\sigma_p`, whose smallest positive root is the conservative
lifetime. With ``k_sigma = 0`` or exact estimates it reduces to the closed form above.

All functions are vectorised over leading batch dimensions.
"""

from __future__ import annotations

import math

import numpy as np

#: Relative speeds (m/s) below this count as zero: the link is predicted to last forever.
_STILL_SPEED2 = 1e-12


def link_lifetime(
    dp: np.ndarray,
    dv: np.ndarray,
    range_m: float,
    sigma_p_m: np.ndarray | float = 0.0,
    sigma_v_mps: np.ndarray | float = 0.0,
    k_sigma: float = 0.0,
    cap_s: float = np.inf,
) -> np.ndarray:
    """Predicted residual link lifetime in seconds.

    Parameters
    ----------
    dp, dv:
        Relative position (m) and velocity (m/s) of the far node, shape ``(..., 2)``.
    range_m:
        Transmission range R.
    sigma_p_m, sigma_v_mps:
        Combined (both nodes) standard deviations of the relative position and velocity,
        broadcastable to ``(...)``.
    k_sigma:
        How many standard deviations the effective range is shrunk by (0: use the means).
    cap_s:
        Lifetimes are clipped to this (an infinite lifetime becomes ``cap_s``).

    Returns
    -------
    Lifetimes of shape ``(...)``; 0 where the nodes are (effectively) out of range now.
    """
    dp = np.asarray(dp, dtype=float)
    dv = np.asarray(dv, dtype=float)
    ks_p = k_sigma * np.asarray(sigma_p_m, dtype=float)
    ks_v = k_sigma * np.asarray(sigma_v_mps, dtype=float)
    r_eff = range_m - ks_p
    a = np.sum(dv * dv, axis=-1) - ks_v * ks_v
    b = np.sum(dp * dv, axis=-1) + r_eff * ks_v
    c = np.sum(dp * dp, axis=-1) - r_eff * r_eff
    a, b, c, r_eff = np.broadcast_arrays(a, b, c, r_eff)

    out = np.full(a.shape, np.inf)
    dead = (c >= 0.0) | (r_eff <= 0.0)
    disc = np.maximum(b * b - a * c, 0.0)
    sq = np.sqrt(disc)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # Both roots of a t^2 + 2 b t + c; since c < 0 the product c / a tells their signs.
        r1 = (-b - sq) / a
        r2 = (-b + sq) / a
        lin = -c / (2.0 * b)  # a == 0: linear equation 2 b t + c = 0
    big = np.inf
    r1 = np.where(r1 > 0.0, r1, big)
    r2 = np.where(r2 > 0.0, r2, big)
    quad = np.minimum(r1, r2)
    linear = np.where(b > 0.0, lin, big)
    flat = np.abs(a) <= _STILL_SPEED2
    out = np.where(flat, linear, quad)
    out = np.where(dead, 0.0, out)
    return np.minimum(out, cap_s)


def sigma_summary(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compact covariance summary of 6-state estimates ``[x, vx, ax, y, vy, ay]``.

    ``cov`` has shape ``(..., 6, 6)``. Returns (sigma_p, sigma_v), each ``(...)``: square roots
    of the largest eigenvalues of the 2x2 position and velocity blocks (m, m/s), the worst-case
    one-dimensional standard deviation in any direction.
    """
    cov = np.asarray(cov, dtype=float)
    pos = cov[..., [0, 3], :][..., :, [0, 3]]
    vel = cov[..., [1, 4], :][..., :, [1, 4]]
    return _largest_sd(pos), _largest_sd(vel)


def _largest_sd(block: np.ndarray) -> np.ndarray:
    """sqrt of the largest eigenvalue of symmetric 2x2 blocks (closed form), shape (...)."""
    a = block[..., 0, 0]
    d = block[..., 1, 1]
    b = 0.5 * (block[..., 0, 1] + block[..., 1, 0])
    lam = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    return np.sqrt(np.maximum(lam, 0.0))


def link_lifetime_scalar(
    dp: tuple[float, float],
    dv: tuple[float, float],
    range_m: float,
    sigma_p_m: float = 0.0,
    sigma_v_mps: float = 0.0,
    k_sigma: float = 0.0,
    cap_s: float = math.inf,
) -> float:
    """:func:`link_lifetime` for one link with plain floats (the router's per-message path,
    where NumPy's call overhead would dominate); same formula, same conventions."""
    return link_lifetime_xy(
        dp[0], dp[1], dv[0], dv[1], range_m, sigma_p_m, sigma_v_mps, k_sigma, cap_s
    )


def link_lifetime_xy(
    dx_m: float,
    dy_m: float,
    dvx_mps: float,
    dvy_mps: float,
    range_m: float,
    sigma_p_m: float,
    sigma_v_mps: float,
    k_sigma: float,
    cap_s: float,
) -> float:
    """:func:`link_lifetime_scalar` with the relative position ``(dx_m, dy_m)`` and velocity
    ``(dvx_mps, dvy_mps)`` as separate floats and every parameter given (no tuples to build
    and unpack: the router predicts a lifetime for every RREQ copy and every recorded
    Hello)."""
    ks_p = k_sigma * sigma_p_m
    ks_v = k_sigma * sigma_v_mps
    r_eff = range_m - ks_p
    c = dx_m * dx_m + dy_m * dy_m - r_eff * r_eff
    if c >= 0.0 or r_eff <= 0.0:
        return 0.0
    a = dvx_mps * dvx_mps + dvy_mps * dvy_mps - ks_v * ks_v
    b = dx_m * dvx_mps + dy_m * dvy_mps + r_eff * ks_v
    if abs(a) <= _STILL_SPEED2:
        t = -c / (2.0 * b) if b > 0.0 else math.inf
    else:
        sq = math.sqrt(max(b * b - a * c, 0.0))
        # the smallest positive root (min of a list of them, without building the list)
        r1, r2 = (-b - sq) / a, (-b + sq) / a
        if r1 > 0.0:
            t = r2 if 0.0 < r2 < r1 else r1
        else:
            t = r2 if r2 > 0.0 else math.inf
    return min(t, cap_s)


def sigma_summary_scalar(cov: tuple[tuple[float, ...], ...]) -> tuple[float, float]:
    """:func:`sigma_summary` of one 6x6 covariance given as nested tuples (floats)."""
    row_x, row_vx, row_y, row_vy = cov[0], cov[1], cov[3], cov[4]
    return (
        _largest_sd_scalar(row_x[0], row_y[3], row_x[3], row_y[0]),
        _largest_sd_scalar(row_vx[1], row_vy[4], row_vx[4], row_vy[1]),
    )


def _largest_sd_scalar(a: float, d: float, b_ij: float, b_ji: float) -> float:
    """:func:`_largest_sd` of the block ``[[a, b_ij], [b_ji, d]]`` with plain floats."""
    b = 0.5 * (b_ij + b_ji)
    lam = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * b)
    return math.sqrt(0.0 if lam < 0.0 else lam)  # max(lam, 0.0): the same value, -0.0 and NaN too
