"""Confidence intervals used by the figures and the verdicts.

* :func:`t_interval` - mean of independent observations with a Student-t 95 % interval.
* :func:`relative_difference` - ``mean(y) / mean(x) - 1`` (e.g. LocPred vs AODV) with a
  95 % interval by the delta method, for paired observations (same mobility, pair and
  seeds: the linearised differences ``(y_i - R x_i) / mean(x)`` carry the pairing) or for
  independent samples (paper mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a two-sided confidence interval; NaN when not computable."""

    value: float
    low: float
    high: float
    n: int
    level: float = 0.95

    @property
    def finite(self) -> bool:
        return bool(np.isfinite([self.value, self.low, self.high]).all())

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2.0


NAN_ESTIMATE = Estimate(float("nan"), float("nan"), float("nan"), 0)


def _finite(values: np.ndarray) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    return arr[np.isfinite(arr)]


def t_interval(values, level: float = 0.95) -> Estimate:
    """Mean of ``values`` (NaNs dropped) with a Student-t interval; n < 2 gives NaN bounds."""
    arr = _finite(values)
    n = arr.size
    if n == 0:
        return NAN_ESTIMATE
    mean = float(arr.mean())
    if n < 2:
        return Estimate(mean, float("nan"), float("nan"), n, level)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * arr.std(ddof=1) / np.sqrt(n))
    return Estimate(mean, mean - half, mean + half, n, level)


def relative_difference(y, x, paired: bool = True, level: float = 0.95) -> Estimate:
    """``mean(y) / mean(x) - 1`` with a delta-method interval.

    Parameters
    ----------
    y, x:
        Observations of the compared and the baseline protocol. Paired: same shape,
        element i of both from the same cell; a cell where either is NaN is dropped.
        Unpaired: independent samples (NaNs dropped separately).
    """
    y_arr = np.asarray(y, dtype=float).ravel()
    x_arr = np.asarray(x, dtype=float).ravel()
    if paired:
        if y_arr.shape != x_arr.shape:
            raise ValueError("paired samples must have the same shape")
        keep = np.isfinite(y_arr) & np.isfinite(x_arr)
        y_arr, x_arr = y_arr[keep], x_arr[keep]
        n = y_arr.size
        if n < 2:
            return Estimate(float("nan"), float("nan"), float("nan"), n, level)
        mx = x_arr.mean()
        if mx == 0:
            return Estimate(float("nan"), float("nan"), float("nan"), n, level)
        ratio = y_arr.mean() / mx
        z = (y_arr - ratio * x_arr) / mx  # influence of each pair on the ratio
        se = z.std(ddof=1) / np.sqrt(n)
        dof = n - 1
    else:
        y_arr, x_arr = _finite(y_arr), _finite(x_arr)
        n = min(y_arr.size, x_arr.size)
        if n < 2:
            return Estimate(float("nan"), float("nan"), float("nan"), n, level)
        mx, my = x_arr.mean(), y_arr.mean()
        if mx == 0:
            return Estimate(float("nan"), float("nan"), float("nan"), n, level)
        ratio = my / mx
        vy = y_arr.var(ddof=1) / y_arr.size / mx**2
        vx = ratio**2 * x_arr.var(ddof=1) / x_arr.size / mx**2
        se = np.sqrt(vy + vx)
        # Welch-Satterthwaite degrees of freedom for the two variance terms.
        denom = (vy**2 / (y_arr.size - 1) if vy else 0) + (vx**2 / (x_arr.size - 1) if vx else 0)
        dof = (vy + vx) ** 2 / denom if denom > 0 else n - 1
    half = float(stats.t.ppf(0.5 + level / 2, dof) * se)
    value = float(ratio - 1.0)
    return Estimate(value, value - half, value + half, int(n), level)


def wilson_interval(successes: int, trials: int, level: float = 0.95) -> Estimate:
    """Share ``successes / trials`` of independent trials with the Wilson score interval
    (always inside [0, 1], unlike the normal-approximation interval)."""
    if trials < 1:
        return Estimate(float("nan"), float("nan"), float("nan"), 0, level)
    z = float(stats.norm.ppf(0.5 + level / 2))
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * np.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return Estimate(
        float(p), float(max(centre - half, 0.0)), float(min(centre + half, 1.0)), trials, level
    )


#: Bootstrap resamples of :func:`bootstrap_mean_interval`.
BOOTSTRAP_RESAMPLES = 2000


def bootstrap_mean_interval(
    values, rng: np.random.Generator, level: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES
) -> Estimate:
    """Mean of ``values`` (NaNs dropped) with a percentile-bootstrap interval.

    Every resampled mean is a mean of observed values, so the interval stays inside the
    range of the data: a PDR interval inside [0, 1], a delay interval >= 0. n < 2 gives NaN
    bounds. ``rng`` is the caller's seeded generator (the report derives it from the
    campaign seed and the figure, so one campaign always draws the same resamples).
    """
    arr = _finite(values)
    n = arr.size
    if n == 0:
        return NAN_ESTIMATE
    mean = float(arr.mean())
    if n < 2:
        return Estimate(mean, float("nan"), float("nan"), n, level)
    means = arr[rng.integers(0, n, size=(resamples, n))].mean(axis=1)
    low, high = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return Estimate(mean, float(low), float(high), n, level)
