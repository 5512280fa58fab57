r"""Performance indices of a state estimator (paper §3.4), plus NEES and NIS.

Every test takes the filter outputs of R Monte Carlo realizations and returns a small frozen
dataclass with its statistic, its bound(s) and a verdict (``passed``). Shapes: innovations
(R, K, m) with NaN where a measurement was missing, innovation covariances S (R, K, m, m),
estimation errors (R, K, n), covariances P (R, K, n, n). To leave out a transient, slice the
time axis before calling.

The innovation tests (zero-mean, whiteness) are the single-sequence tests of Candy (2009)
applied to the *standardised* innovation components :math:`e_{k,i} = \nu_{k,i}/\sqrt{S_{k,ii}}`:
the innovation variance changes along the track (it depends on the distance to the
stations), and a heteroscedastic white sequence would not have the ±1.96/√N spread the
whiteness bounds assume. With R realizations the samples of all realizations are pooled
(R = 1 is exactly the single-run test); the share of realizations that pass on their own is
reported as well.

Band tests (WSSR, NEES, NIS) compare a statistic at every step with its 95 % chi^2 region.
Even a perfect filter is outside a pointwise 95 % region at about 5 % of the steps, so a
"never outside" verdict would reject a perfect filter most of the time. The verdicts are:

- WSSR: never above the *simultaneous* threshold (Bonferroni over the windows), which a
  consistent filter passes with probability >= 95 % (the paper's "never exceeded", with a
  family-wise size); the pointwise 95 % threshold and the share of windows above it are
  reported too.
- NEES, NIS: at most ``max_outside_fraction`` (default 10 %, twice the nominal 5 %) of the
  steps outside the pointwise two-sided 95 % band of the realization average.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ugvnet.errors import require


def _z(confidence: float) -> float:
    return float(stats.norm.ppf(0.5 + confidence / 2.0))


def standardized_innovations(innovations: np.ndarray, S: np.ndarray) -> np.ndarray:
    """e_{k,i} = nu_{k,i} / sqrt(S_{k,ii}); (R, K, m) -> (R, K, m), NaN stays NaN."""
    var = np.diagonal(S, axis1=-2, axis2=-1)
    return innovations / np.sqrt(var)


# --------------------------------------------------------------------------- zero mean
@dataclass(frozen=True)
class ZeroMeanTest:
    """Zero-mean test per innovation component (95 %: |mean| < 1.96 sqrt(var / N)).

    statistic: pooled sample mean of each standardised component, (m,). bound: (m,).
    passed: (m,). samples: valid samples per component, (m,). realization_pass_fraction:
    share of realizations whose own mean is inside their own bound, (m,).
    realization_passed: that verdict per realization and component, (R, m).
    """

    statistic: np.ndarray
    bound: np.ndarray
    passed: np.ndarray
    samples: np.ndarray
    realization_pass_fraction: np.ndarray
    confidence: float
    realization_passed: np.ndarray


def realization_moments(e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per realization and component of ``e`` (R, K, m): the valid (non-NaN) sample count,
    the sample mean and the sum of squared deviations from that mean, each (R, m)."""
    e = np.asarray(e, dtype=float)
    valid = np.isfinite(e)
    n_r = valid.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_r = np.where(valid, e, 0.0).sum(axis=1) / n_r
        m2_r = (np.where(valid, (e - mean_r[:, None]) ** 2, 0.0)).sum(axis=1)
    return n_r, mean_r, m2_r


def realization_mean_passed(
    n_r: np.ndarray, mean_r: np.ndarray, m2_r: np.ndarray, confidence: float
) -> np.ndarray:
    """Per realization and component (R, m): its own mean lies within z sqrt(var / N)."""
    z = _z(confidence)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(mean_r) < z * np.sqrt(m2_r / n_r / n_r)


def zero_mean_from_moments(
    samples: np.ndarray,
    mean: np.ndarray,
    m2: np.ndarray,
    realization_passed: np.ndarray,
    confidence: float,
) -> ZeroMeanTest:
    """The pooled zero-mean test from the pooled count, mean and sum of squared deviations
    (each (m,)) and the per-realization verdicts (R, m)."""
    z = _z(confidence)
    with np.errstate(invalid="ignore", divide="ignore"):
        bound = z * np.sqrt(m2 / samples / samples)
    return ZeroMeanTest(
        statistic=mean,
        bound=bound,
        passed=np.abs(mean) < bound,
        samples=samples,
        realization_pass_fraction=realization_passed.mean(axis=0),
        confidence=confidence,
        realization_passed=realization_passed,
    )


def zero_mean_test(e: np.ndarray, confidence: float = 0.95) -> ZeroMeanTest:
    """Test that each component of ``e`` (R, K, m) (standardised innovations) has mean 0.

    Candy's test: the sample mean m = (1/N) sum e_k lies within z sqrt(var / N), var the
    sample variance R_ee(0), N the number of valid (non-NaN) samples.

    The bound treats the N samples as independent: true across realizations, and within one
    for a consistent filter (white innovations). With autocorrelation rho(tau) a
    realization's mean has variance (var / K)(1 + 2 sum_tau (1 - tau/K) rho(tau)); the
    tracking study's EKF has 1 + 2 sum rho < 1 (0.36-0.89 per station, paper and
    random-truth presets), so there the bound is conservative. Its power grows as sqrt(N):
    at 10 000 realizations x 501 steps the bound is 0.00088 sigma, and the filters' small
    real biases (0.004-0.035 sigma, EKF and UKF alike) are rejected, as they should be
    (``benchmarks/zero_mean_bias.py``, docs/tracking.md).
    """
    e = np.asarray(e, dtype=float)
    valid = np.isfinite(e)
    n_r, mean_r, m2_r = realization_moments(e)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n_r.sum(axis=0)
        mean = np.where(valid, e, 0.0).sum(axis=(0, 1)) / n
        m2 = (np.where(valid, (e - mean) ** 2, 0.0)).sum(axis=(0, 1))
    return zero_mean_from_moments(
        n, mean, m2, realization_mean_passed(n_r, mean_r, m2_r, confidence), confidence
    )


# --------------------------------------------------------------------------- whiteness
@dataclass(frozen=True)
class WhitenessTest:
    """Whiteness test per innovation component.

    autocorrelation: pooled normalised sample autocovariance rho(tau) for lags 1..N-1,
    shape (m, N-1). bound: ±z/sqrt(N_valid), (m,). fraction_outside: share of lags with
    |rho| > bound, (m,). passed: fraction_outside < max_outside_fraction (white), (m,).
    realization_pass_fraction: share of realizations white on their own, (m,).
    realization_passed: that verdict per realization and component, (R, m).
    """

    autocorrelation: np.ndarray
    bound: np.ndarray
    fraction_outside: np.ndarray
    passed: np.ndarray
    realization_pass_fraction: np.ndarray
    max_outside_fraction: float
    confidence: float
    realization_passed: np.ndarray


def autocovariance_sums(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lagged product sums of the centred, zero-filled series along axis 1.

    e: (R, K, m) with NaN for missing. Returns sums (R, K, m) with sums[:, tau] =
    sum_t c_t c_{t+tau} over pairs with both samples valid, and valid counts (R, m). Each
    realization's sums depend on its own series only (the streaming study adds them up
    chunk by chunk, :mod:`ugvnet.estimation.streaming`).
    """
    valid = np.isfinite(e)
    n = valid.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(valid, e, 0.0).sum(axis=1) / n
    c = np.where(valid, e - mean[:, None], 0.0)
    K = e.shape[1]
    nfft = 1 << int(np.ceil(np.log2(max(2 * K - 1, 1))))
    spec = np.fft.rfft(c, n=nfft, axis=1)
    sums = np.fft.irfft(spec * np.conj(spec), n=nfft, axis=1)[:, :K]
    return sums, n


def lags_outside(sums: np.ndarray, n_r: np.ndarray, confidence: float) -> np.ndarray:
    """Per realization and component, the share of lags 1..N-1 whose rho(tau) lies
    outside ±z/sqrt(N_valid): sums (R, K, m) and counts (R, m) of
    :func:`autocovariance_sums`; returns (R, m)."""
    z = _z(confidence)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho_r = sums[:, 1:] / sums[:, :1]  # (R, K-1, m)
        return (np.abs(rho_r) > (z / np.sqrt(n_r))[:, None, :]).mean(axis=1)


def whiteness_from_sums(
    pooled: np.ndarray,
    samples: np.ndarray,
    outside_r: np.ndarray,
    confidence: float,
    max_outside_fraction: float,
) -> WhitenessTest:
    """The whiteness test from the lagged sums summed over realizations (K, m), the valid
    samples per component (m,) and each realization's share of lags outside (R, m)."""
    z = _z(confidence)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = (pooled[1:] / pooled[:1]).T  # (m, K-1)
        bound = z / np.sqrt(samples)
    frac = (np.abs(rho) > bound[:, None]).mean(axis=1)
    return WhitenessTest(
        autocorrelation=rho,
        bound=bound,
        fraction_outside=frac,
        passed=frac < max_outside_fraction,
        realization_pass_fraction=(outside_r < max_outside_fraction).mean(axis=0),
        max_outside_fraction=max_outside_fraction,
        confidence=confidence,
        realization_passed=outside_r < max_outside_fraction,
    )


def whiteness_test(
    e: np.ndarray, confidence: float = 0.95, max_outside_fraction: float = 0.05
) -> WhitenessTest:
    """Whiteness test of each component of ``e`` (R, K, m) (standardised innovations).

    rho(tau) = R_ee(tau) / R_ee(0) with the biased estimator R_ee(tau) = (1/N) sum_t
    c_t c_{t+tau} (c the centred sequence, missing samples contributing nothing); pooled over
    realizations. White when *fewer* than ``max_outside_fraction`` of the lags 1..N-1 fall
    outside ±z/sqrt(N). (The paper's sentence says "lie within"; read literally it would
    call a white sequence coloured, so it is a typo for "outside", as in Candy 2009.)
    """
    require(e.shape[1] >= 2, "innovations", e.shape, "at least 2 time steps")
    sums, n_r = autocovariance_sums(np.asarray(e, dtype=float))
    return whiteness_from_sums(
        sums.sum(axis=0),
        n_r.sum(axis=0),
        lags_outside(sums, n_r, confidence),
        confidence,
        max_outside_fraction,
    )


# --------------------------------------------------------------------------- quadratic forms
def innovation_quadratic_form(
    innovations: np.ndarray, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """nu_o^T S_oo^-1 nu_o over the observed components at every step, and their count.

    innovations (R, K, m) (NaN: missing), S (R, K, m, m). Returns q (R, K) and dof (R, K).
    Exact for any pattern of missing components: the missing rows/columns of S are replaced
    by the identity, so the masked S is block diagonal.
    """
    nu = np.asarray(innovations, dtype=float)
    obs = np.isfinite(nu)
    both = obs[..., :, None] & obs[..., None, :]
    eye = np.eye(nu.shape[-1], dtype=bool)
    Sm = np.where(both, S, 0.0) + (~obs)[..., :, None] * eye
    nu0 = np.where(obs, nu, 0.0)
    q = np.einsum("...i,...i->...", nu0, np.linalg.solve(Sm, nu0[..., None])[..., 0])
    return q, obs.sum(axis=-1)


def nees_values(errors: np.ndarray, P: np.ndarray) -> np.ndarray:
    """e^T P^-1 e for errors (R, K, n) and covariances (R, K, n, n); returns (R, K)."""
    e = np.asarray(errors, dtype=float)
    return np.einsum("...i,...i->...", e, np.linalg.solve(P, e[..., None])[..., 0])


# --------------------------------------------------------------------------- WSSR
@dataclass(frozen=True)
class WssrTest:
    """Weighted sum of squared residuals over a sliding window of ``window`` steps.

    wssr: per realization (R, W) for the W = K - window + 1 windows (window l ends at step
    l + window - 1). mean_wssr: realization average (W,). threshold: pointwise
    ``confidence`` chi^2 threshold of the average (W,). simultaneous_threshold: Bonferroni
    threshold over the W windows (W,). statistic: max over windows of
    mean_wssr / simultaneous_threshold; bound: 1. passed: statistic < 1 (never exceeded).
    fraction_above: share of windows with mean_wssr above the pointwise threshold.
    realization_pass_fraction: share of realizations whose own WSSR never exceeds their own
    simultaneous threshold.
    """

    window: int
    wssr: np.ndarray
    mean_wssr: np.ndarray
    threshold: np.ndarray
    simultaneous_threshold: np.ndarray
    statistic: float
    bound: float
    passed: bool
    fraction_above: float
    realization_pass_fraction: float
    confidence: float
    #: The per-realization verdict behind realization_pass_fraction, (R,).
    realization_passed: np.ndarray


def _window_sums(a: np.ndarray, window: int) -> np.ndarray:
    c = np.cumsum(a, axis=-1, dtype=float)
    c = np.concatenate([np.zeros((*a.shape[:-1], 1)), c], axis=-1)
    return c[..., window:] - c[..., :-window]


def wssr_windows(q: np.ndarray, dof: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per realization, the WSSR of every window and its degrees of freedom, both (R, W)
    with W = K - window + 1, from the quadratic forms and their counts (R, K) of
    :func:`innovation_quadratic_form`."""
    return _window_sums(q, window), _window_sums(dof.astype(float), window)


def _chi2_ppf(p: float, dof: np.ndarray) -> np.ndarray:
    """chi2.ppf(p, dof) for an array of (few distinct) degrees of freedom, evaluated once
    per distinct value."""
    values, inverse = np.unique(dof, return_inverse=True)
    return stats.chi2.ppf(p, values)[inverse.reshape(np.shape(dof))]


def wssr_realization_passed(wssr: np.ndarray, dof_w: np.ndarray, confidence: float) -> np.ndarray:
    """Per realization (R,): its WSSR (R, W) stays below its own simultaneous (Bonferroni
    over the W windows) ``confidence`` chi^2 threshold in every window."""
    family = 1.0 - (1.0 - confidence) / wssr.shape[1]
    return np.asarray((wssr < _chi2_ppf(family, dof_w)).all(axis=1))


def wssr_from_sums(
    window: int,
    wssr: np.ndarray,
    wssr_sum: np.ndarray,
    dof_sum: np.ndarray,
    realization_passed: np.ndarray,
    confidence: float,
) -> WssrTest:
    """The WSSR test from the per-realization WSSR (R, W), its sum over realizations (W,),
    the summed degrees of freedom (W,) and the per-realization verdicts (R,)."""
    R = realization_passed.shape[0]
    n_windows = wssr_sum.shape[0]
    mean_wssr = wssr_sum / R
    threshold = stats.chi2.ppf(confidence, dof_sum) / R
    family = 1.0 - (1.0 - confidence) / n_windows
    simultaneous = stats.chi2.ppf(family, dof_sum) / R
    ratio = mean_wssr / simultaneous
    return WssrTest(
        window=window,
        wssr=wssr,
        mean_wssr=mean_wssr,
        threshold=threshold,
        simultaneous_threshold=simultaneous,
        statistic=float(np.max(ratio)),
        bound=1.0,
        passed=bool(np.max(ratio) < 1.0),
        fraction_above=float(np.mean(mean_wssr > threshold)),
        realization_pass_fraction=float(np.mean(realization_passed)),
        confidence=confidence,
        realization_passed=realization_passed,
    )


def wssr_test(
    innovations: np.ndarray, S: np.ndarray, window: int = 20, confidence: float = 0.95
) -> WssrTest:
    """WSSR test: rho(l) = sum over the window of nu_k^T S_k^-1 nu_k, ~ chi^2(window * m).

    Missing components reduce the degrees of freedom of their window. The average over R
    realizations times R is chi^2 with the summed degrees of freedom.
    """
    K = innovations.shape[1]
    require(1 <= window <= K, "wssr_window", window, f"an integer in [1, {K}] (steps)")
    wssr, dof_w = wssr_windows(*innovation_quadratic_form(innovations, S), window)
    return wssr_from_sums(
        window,
        wssr,
        wssr.sum(axis=0),
        dof_w.sum(axis=0),
        wssr_realization_passed(wssr, dof_w, confidence),
        confidence,
    )


# --------------------------------------------------------------------------- NEES / NIS
@dataclass(frozen=True)
class ChiSquareBandTest:
    """A realization-averaged chi^2 statistic (NEES or NIS) against its two-sided band.

    values: average over realizations per step (K,). lower, upper: pointwise two-sided
    ``confidence`` band of that average (K,). expected: its mean under consistency (K,)
    (the state or observed-measurement dimension). time_average: mean of ``values``.
    fraction_above, fraction_below, fraction_outside: shares of the steps. passed:
    fraction_outside <= max_outside_fraction.
    """

    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    expected: np.ndarray
    time_average: float
    fraction_above: float
    fraction_below: float
    fraction_outside: float
    passed: bool
    max_outside_fraction: float
    confidence: float
    #: Per realization: at most max_outside_fraction of its own steps outside the pointwise
    #: two-sided ``confidence`` chi^2(dof) interval of a single value, (R,).
    realization_passed: np.ndarray


def band_realization_passed(
    values: np.ndarray,
    dof: np.ndarray | int,
    confidence: float = 0.95,
    max_outside_fraction: float = 0.10,
) -> np.ndarray:
    """Per realization (R,): at most ``max_outside_fraction`` of its steps have a value
    (R, K) outside the pointwise two-sided ``confidence`` chi^2(dof) interval."""
    dof_rk = np.broadcast_to(np.asarray(dof, dtype=float), values.shape)
    lo_rk = _chi2_ppf((1.0 - confidence) / 2.0, dof_rk)
    hi_rk = _chi2_ppf((1.0 + confidence) / 2.0, dof_rk)
    outside_r = ((values < lo_rk) | (values > hi_rk)).mean(axis=1)
    return outside_r <= max_outside_fraction


def band_from_sums(
    value_sum: np.ndarray,
    dof_sum: np.ndarray,
    realization_passed: np.ndarray,
    confidence: float = 0.95,
    max_outside_fraction: float = 0.10,
) -> ChiSquareBandTest:
    """The band test from the per-step sums over realizations of the values (K,) and of
    their degrees of freedom (K,), and the per-realization verdicts (R,)."""
    R = realization_passed.shape[0]
    D = dof_sum
    mean = value_sum / R
    lo = stats.chi2.ppf((1.0 - confidence) / 2.0, D) / R
    hi = stats.chi2.ppf((1.0 + confidence) / 2.0, D) / R
    above = float(np.mean(mean > hi))
    below = float(np.mean(mean < lo))
    return ChiSquareBandTest(
        values=mean,
        lower=lo,
        upper=hi,
        expected=D / R,
        time_average=float(mean.mean()),
        fraction_above=above,
        fraction_below=below,
        fraction_outside=above + below,
        passed=above + below <= max_outside_fraction,
        max_outside_fraction=max_outside_fraction,
        confidence=confidence,
        realization_passed=realization_passed,
    )


def chi_square_band_test(
    values: np.ndarray,
    dof: np.ndarray | int,
    confidence: float = 0.95,
    max_outside_fraction: float = 0.10,
) -> ChiSquareBandTest:
    """Band test for per-realization chi^2 values (R, K) with degrees of freedom ``dof``.

    R times the realization average is chi^2 with sum_r dof_rk degrees of freedom, so the
    band of the average is chi2.ppf((1 -+ confidence)/2, D_k) / R.
    """
    values = np.asarray(values, dtype=float)
    return band_from_sums(
        values.sum(axis=0),
        np.broadcast_to(np.asarray(dof, dtype=float), values.shape).sum(axis=0),
        band_realization_passed(values, dof, confidence, max_outside_fraction),
        confidence,
        max_outside_fraction,
    )


def nees_test(
    errors: np.ndarray,
    P: np.ndarray,
    confidence: float = 0.95,
    max_outside_fraction: float = 0.10,
) -> ChiSquareBandTest:
    """Average normalised estimation error squared, e^T P^-1 e, against its chi^2(n) band.

    errors: true minus estimated state (R, K, n); P: the filter's covariance (R, K, n, n).
    """
    return chi_square_band_test(
        nees_values(errors, P), errors.shape[-1], confidence, max_outside_fraction
    )


def nis_test(
    innovations: np.ndarray,
    S: np.ndarray,
    confidence: float = 0.95,
    max_outside_fraction: float = 0.10,
) -> ChiSquareBandTest:
    """Average normalised innovation squared against its chi^2 band (observed dimension)."""
    q, dof = innovation_quadratic_form(innovations, S)
    return chi_square_band_test(q, dof, confidence, max_outside_fraction)


# --------------------------------------------------------------------------- RMSE
def rmse(errors: np.ndarray) -> np.ndarray:
    """Root mean square over realizations of each state error: (R, K, n) -> (K, n)."""
    return np.sqrt(np.mean(np.asarray(errors, dtype=float) ** 2, axis=0))


def combined_rmse(errors: np.ndarray, components: tuple[int, ...]) -> np.ndarray:
    """sqrt(E[sum_i e_i^2]) over the given state components, e.g. (0, 3) for position (m).

    errors: (R, K, n); returns (K,).
    """
    e = np.asarray(errors, dtype=float)[..., list(components)]
    return np.sqrt(np.mean(np.sum(e * e, axis=-1), axis=0))
