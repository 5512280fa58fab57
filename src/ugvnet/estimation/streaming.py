r"""The §3.4 indices, NEES, NIS and the RMSE accumulated over chunks of realizations.

The tracking study in ``summary`` mode (:func:`ugvnet.estimation.study.run_tracking_study`)
filters the realizations a chunk at a time and hands each chunk's filter outputs to a
:class:`IndexAccumulator`, which keeps only what the indices need and forgets the chunk's
covariances. What it keeps, and why that gives the full-storage numbers:

- sums over realizations of everything the tests average over realizations: squared
  errors per step and state (RMSE), NEES and NIS values and their degrees of freedom per
  step, WSSR and its degrees of freedom per window, the lagged innovation products per lag
  and station (the pooled whiteness test: its autocorrelation is a ratio of sums over
  realizations, so the per-lag sums are exact; no innovation sequence is kept), counts
  inside two sigma;
- the pooled zero-mean test's count, mean and sum of squared deviations per station,
  merged chunk by chunk with Chan et al.'s pairwise update
  :math:`M_2 = M_{2,a} + M_{2,b} + \delta^2 n_a n_b / (n_a + n_b)` (exact in exact
  arithmetic, and free of the cancellation of a sum of squares);
- per realization only its verdicts (booleans, (R,) or (R, m)), its WSSR per window
  (R, W) (a :class:`~ugvnet.estimation.indices.WssrTest` field) and, for the distance
  breakdown, its position error summed over the steps after the transient (R,).

Everything a test decides about one realization depends on that realization alone, so it is
computed on the chunk with the same functions as the full-storage study. The results equal
the full-storage ones up to the order of floating-point additions (relative differences of
order 1e-15); the chunk size changes nothing else.

Memory: O(R (m + W)) for the verdicts and WSSR, O(K (n + m) + K m) for the sums, independent
of the chunk; the chunk's own filter outputs are the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ugvnet.estimation import indices as ix
from ugvnet.estimation.base import FilterResult
from ugvnet.mobility.gauss_markov import ACC_IDX, POS_IDX, VEL_IDX


@dataclass(frozen=True)
class Indices:
    """Every index of one estimator over all realizations (what the study reports).

    zero_mean_family, whiteness_family: the per-realization verdicts (R, m) at the
    family-wise (Bonferroni) level of :func:`ugvnet.estimation.study.realization_checks`.
    rmse_prior, rmse_post: (K, 6). position_rmse, velocity_rmse, acceleration_rmse,
    speed_rmse: (K,) from x(k|k). within_two_sigma_prior: share of (realization, step, axis)
    errors of x(k|k-1) after the transient inside 2 sigma of P(k|k-1), per state group.
    """

    zero_mean: ix.ZeroMeanTest
    whiteness: ix.WhitenessTest
    wssr: ix.WssrTest
    nees: ix.ChiSquareBandTest
    nis: ix.ChiSquareBandTest
    zero_mean_family: np.ndarray
    whiteness_family: np.ndarray
    rmse_prior: np.ndarray
    rmse_post: np.ndarray
    position_rmse: np.ndarray
    velocity_rmse: np.ndarray
    acceleration_rmse: np.ndarray
    speed_rmse: np.ndarray
    within_two_sigma_prior: dict[str, float]


#: State groups of the two-sigma shares, in report order.
TWO_SIGMA_GROUPS = {"position": POS_IDX, "velocity": VEL_IDX, "acceleration": ACC_IDX}


def speed_errors(truth: np.ndarray, x_post: np.ndarray) -> np.ndarray:
    """Estimated minus true speed (R, K) from truth (R, K+1, 6) and x(k|k) (R, K, 6), m/s."""
    return np.hypot(x_post[..., 1], x_post[..., 4]) - np.hypot(truth[:, 1:, 1], truth[:, 1:, 4])


def position_error_after(truth: np.ndarray, x_post: np.ndarray, k0: int) -> np.ndarray:
    """Per realization, sum over steps k >= k0 of the squared position error of x(k|k),
    (R,) m^2 (the distance breakdown's RMSE of a group is sqrt(sum / (runs * steps)))."""
    err = truth[:, 1 + k0 :][..., list(POS_IDX)] - x_post[:, k0:][..., list(POS_IDX)]
    return np.sum(err * err, axis=(1, 2))


class IndexAccumulator:
    """Accumulates one estimator's indices over chunks of realizations (module docstring).

    Parameters
    ----------
    runs, steps, measurements: R, K and m of the whole study.
    k0: first step after the transient. wssr_window: WSSR window (steps).
    confidence: level of every test (0.95). family_confidence: the per-realization
    Bonferroni level of the zero-mean and whiteness checks. max_outside_fraction: the
    NEES/NIS tolerance.

    Feed the chunks in realization order with :meth:`add`; :meth:`result` after the last.
    """

    def __init__(
        self,
        runs: int,
        steps: int,
        measurements: int,
        k0: int,
        wssr_window: int,
        confidence: float,
        family_confidence: float,
        max_outside_fraction: float,
    ) -> None:
        K, m, n = steps, measurements, 6
        Kw = K - k0
        self._runs, self._k0, self._window = runs, k0, wssr_window
        self._conf, self._family, self._tol = confidence, family_confidence, max_outside_fraction
        self._seen = 0
        self._sq_prior = np.zeros((K, n))
        self._sq_post = np.zeros((K, n))
        self._sq_speed = np.zeros(K)
        self._inside = dict.fromkeys(TWO_SIGMA_GROUPS, 0)
        self._inside_total = 0
        # pooled zero-mean moments per station: count, mean, sum of squared deviations
        self._n = np.zeros(m, dtype=np.int64)
        self._mean = np.zeros(m)
        self._m2 = np.zeros(m)
        self._lag_sums = np.zeros((Kw, m))
        self._lag_samples = np.zeros(m, dtype=np.int64)
        W = Kw - wssr_window + 1
        self._wssr_sum = np.zeros(W)
        self._wssr_dof = np.zeros(W)
        self._nees_sum, self._nees_dof = np.zeros(Kw), np.zeros(Kw)
        self._nis_sum, self._nis_dof = np.zeros(Kw), np.zeros(Kw)
        self._parts: dict[str, list[np.ndarray]] = {
            key: []
            for key in (
                "zero_mean",
                "zero_mean_family",
                "white_outside",
                "white_outside_family",
                "wssr",
                "wssr_passed",
                "nees_passed",
                "nis_passed",
            )
        }

    def add(self, truth: np.ndarray, result: FilterResult) -> None:
        """One chunk: its true states (C, K+1, 6) and its filter outputs (C, K, ...)."""
        k0 = self._k0
        C = truth.shape[0]
        self._seen += C
        err_prior = truth[:, 1:] - result.x_prior
        err_post = truth[:, 1:] - result.x_post
        self._sq_prior += (err_prior**2).sum(axis=0)
        self._sq_post += (err_post**2).sum(axis=0)
        self._sq_speed += (speed_errors(truth, result.x_post) ** 2).sum(axis=0)

        P_prior = result.P_prior[:, k0:]
        sd = np.sqrt(np.diagonal(P_prior, axis1=-2, axis2=-1))
        late = err_prior[:, k0:]
        for key, idx in TWO_SIGMA_GROUPS.items():
            cols = list(idx)
            self._inside[key] += int(np.sum(np.abs(late[..., cols]) <= 2.0 * sd[..., cols]))
        self._inside_total += late[..., list(POS_IDX)].size

        innov, S = result.innovations[:, k0:], result.S[:, k0:]
        e = ix.standardized_innovations(innov, S)
        self._add_zero_mean(e)
        sums, n_r = ix.autocovariance_sums(e)
        self._lag_sums += sums.sum(axis=0)
        self._lag_samples += n_r.sum(axis=0)
        self._parts["white_outside"].append(ix.lags_outside(sums, n_r, self._conf))
        self._parts["white_outside_family"].append(ix.lags_outside(sums, n_r, self._family))

        q, dof = ix.innovation_quadratic_form(innov, S)  # (C, K'): WSSR and NIS
        wssr, dof_w = ix.wssr_windows(q, dof, self._window)
        self._wssr_sum += wssr.sum(axis=0)
        self._wssr_dof += dof_w.sum(axis=0)
        self._parts["wssr"].append(wssr)
        self._parts["wssr_passed"].append(ix.wssr_realization_passed(wssr, dof_w, self._conf))

        nees = ix.nees_values(err_post[:, k0:], result.P_post[:, k0:])
        self._nees_sum += nees.sum(axis=0)
        n = err_post.shape[-1]  # NEES of the whole state: chi^2(n)
        self._nees_dof += float(n * C)
        self._parts["nees_passed"].append(
            ix.band_realization_passed(nees, n, self._conf, self._tol)
        )
        self._nis_sum += q.sum(axis=0)
        self._nis_dof += dof.sum(axis=0)
        self._parts["nis_passed"].append(ix.band_realization_passed(q, dof, self._conf, self._tol))

    def _add_zero_mean(self, e: np.ndarray) -> None:
        n_r, mean_r, m2_r = ix.realization_moments(e)
        self._parts["zero_mean"].append(ix.realization_mean_passed(n_r, mean_r, m2_r, self._conf))
        self._parts["zero_mean_family"].append(
            ix.realization_mean_passed(n_r, mean_r, m2_r, self._family)
        )
        valid = np.isfinite(e)
        n_c = valid.sum(axis=(0, 1))
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_c = np.where(valid, e, 0.0).sum(axis=(0, 1)) / n_c
            m2_c = np.where(valid, (e - mean_c) ** 2, 0.0).sum(axis=(0, 1))
        total = self._n + n_c
        has = n_c > 0  # a station missed in every sample of the chunk adds nothing
        with np.errstate(invalid="ignore", divide="ignore"):
            delta = mean_c - self._mean
            mean = self._mean + delta * (n_c / total)
            m2 = self._m2 + m2_c + delta**2 * (self._n * n_c / total)
        self._mean = np.where(has, mean, self._mean)
        self._m2 = np.where(has, m2, self._m2)
        self._n = total

    def result(self) -> Indices:
        """The indices over every realization added (all R of the study)."""
        R = self._runs
        if self._seen != R:
            raise RuntimeError(f"{self._seen} of {R} realizations were accumulated")
        parts = {key: np.concatenate(chunks) for key, chunks in self._parts.items()}
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(self._n > 0, self._mean, np.nan)
            m2 = np.where(self._n > 0, self._m2, np.nan)
        zero_mean = ix.zero_mean_from_moments(self._n, mean, m2, parts["zero_mean"], self._conf)
        whiteness = ix.whiteness_from_sums(
            self._lag_sums, self._lag_samples, parts["white_outside"], self._conf, 0.05
        )
        wssr = ix.wssr_from_sums(
            self._window,
            parts["wssr"],
            self._wssr_sum,
            self._wssr_dof,
            parts["wssr_passed"],
            self._conf,
        )
        nees = ix.band_from_sums(
            self._nees_sum, self._nees_dof, parts["nees_passed"], self._conf, self._tol
        )
        nis = ix.band_from_sums(
            self._nis_sum, self._nis_dof, parts["nis_passed"], self._conf, self._tol
        )
        post = self._sq_post

        def pair(idx: tuple[int, ...]) -> np.ndarray:
            return np.sqrt((post[:, idx[0]] + post[:, idx[1]]) / R)

        return Indices(
            zero_mean=zero_mean,
            whiteness=whiteness,
            wssr=wssr,
            nees=nees,
            nis=nis,
            zero_mean_family=parts["zero_mean_family"],
            whiteness_family=parts["white_outside_family"] < whiteness.max_outside_fraction,
            rmse_prior=np.sqrt(self._sq_prior / R),
            rmse_post=np.sqrt(post / R),
            position_rmse=pair(POS_IDX),
            velocity_rmse=pair(VEL_IDX),
            acceleration_rmse=pair(ACC_IDX),
            speed_rmse=np.sqrt(self._sq_speed / R),
            within_two_sigma_prior={
                key: count / self._inside_total for key, count in self._inside.items()
            },
        )
