"""The paper preset (§5.1 as written) and the random-truth preset of the tracking study.

Acceptance of issue 12: at 100 realizations the paper preset's position RMSE lies within
±10 % of sqrt(PCRLB) under the estimator's model after the transient, at several seeds, and
the consistency verdicts (share of realizations passing, Wilson CI against 95 %) are the
same at seeds 1, 2 and 2016.
"""

import numpy as np
import pytest
from scipy import stats

from ugvnet.errors import InputError
from ugvnet.estimation import indices as ix
from ugvnet.estimation.config import TRACKING_PRESETS, load_tracking_config
from ugvnet.estimation.study import run_tracking_study, speed_convergence_time
from ugvnet.report.verdicts import consistency_verdict

SEEDS = (1, 2, 2016)
TESTS = ("zero_mean", "whiteness", "wssr", "nees", "nis")


@pytest.fixture(scope="module")
def paper_studies():
    return {s: run_tracking_study(load_tracking_config(None, "paper", seed=s)) for s in SEEDS}


def test_paper_preset_has_one_noise_free_track(paper_studies) -> None:
    study = paper_studies[1]
    assert study.config.runs == 100 and study.config.truth_sigma_w == 0.0
    # Every realization has the same truth: only the measurement noise differs.
    np.testing.assert_array_equal(study.truth, np.broadcast_to(study.truth[:1], study.truth.shape))
    assert not study.summary["truth_varies"]
    assert "distance_breakdown" not in study.summary
    # Less process noise cannot lower the information: the true model's bound is tighter.
    est = np.diagonal(study.bound.filtered, axis1=-2, axis2=-1)
    true = np.diagonal(study.true_bound.filtered, axis1=-2, axis2=-1)
    assert np.all(true <= est * (1 + 1e-9))
    assert true[-1, 0] < 0.5 * est[-1, 0]


@pytest.mark.parametrize("seed", SEEDS)
def test_paper_preset_position_rmse_is_within_ten_percent_of_the_bound(paper_studies, seed):
    ekf = paper_studies[seed].summary["estimators"]["ekf"]
    ratio = ekf["rmse_over_sqrt_bound"]["estimator_model"]["position"]
    assert 0.9 <= ratio <= 1.1, ratio
    # ... and the per-state ratios are reported for both bounds.
    for bound in ("estimator_model", "true_model"):
        assert {"x", "vx", "ax", "y", "vy", "ay"} <= set(ekf["rmse_over_sqrt_bound"][bound])


def test_consistency_verdicts_do_not_change_between_seeds(paper_studies) -> None:
    verdicts = {
        seed: {
            t: consistency_verdict(
                study.summary["estimators"]["ekf"]["realization_checks"][t]["passed"],
                study.summary["estimators"]["ekf"]["realization_checks"][t]["runs"],
            ).verdict
            for t in TESTS
        }
        for seed, study in paper_studies.items()
    }
    assert verdicts[1] == verdicts[2] == verdicts[2016], verdicts
    # The noise-free truth makes the sigma_w = 0.5 filter under-confident: NEES fails.
    assert verdicts[1]["nees"] == "not reproduced"
    assert verdicts[1]["zero_mean"] == verdicts[1]["whiteness"] == "reproduced"


def test_the_pooled_zero_mean_rejection_is_a_bias_not_a_too_narrow_bound(paper_studies) -> None:
    # At 10 000 realizations x 501 steps the pooled test's bound is 1.96 / sqrt(5.0e6) =
    # 0.00088 sigma, and it rejects. Candy's bound sqrt(var / N) treats the N samples as
    # independent; a realization's innovations with autocorrelation rho(tau) have a mean
    # of variance (var / K) (1 + 2 sum_tau (1 - tau / K) rho(tau)), so a positive
    # correlation would make the bound too narrow. Realizations are independent, so the
    # batch-means standard error sd(realization means) / sqrt(R) is right whatever that
    # correlation (all realizations have the same K here: no missed readings). Check both on
    # the 300 realizations of the three seeds: Candy's is not the narrower one (the filter
    # assumes process noise the truth lacks, so its innovations are negatively correlated
    # and Candy's bound is conservative), and the centre station's mean is many
    # batch-means standard errors from zero: a real bias of the filter, which no threshold
    # should hide (benchmarks/zero_mean_bias.py, 1000 realizations: 0.025 sigma, 31 batch
    # standard errors; the UKF's is 0.035 sigma, so it is not the EKF's linearisation).
    parts = []
    for study in paper_studies.values():
        result, k0 = study.outcomes["ekf"].result, study.transient_index
        parts.append(ix.standardized_innovations(result.innovations[:, k0:], result.S[:, k0:]))
    e = np.concatenate(parts)
    assert np.isfinite(e).all()
    pooled = ix.zero_mean_test(e)
    mean_r = e.mean(axis=1)  # (R, m)
    batch_se = mean_r.std(axis=0, ddof=1) / np.sqrt(e.shape[0])
    candy_se = pooled.bound / stats.norm.ppf(0.975)
    assert np.all(candy_se >= 0.9 * batch_se), candy_se / batch_se
    assert abs(pooled.statistic[0]) > 8 * batch_se[0], pooled.statistic[0] / batch_se[0]


def test_random_truth_preset_breaks_rmse_down_by_distance() -> None:
    cfg = load_tracking_config(None, "random-truth", runs=40, duration_s=120.0, seed=5)
    study = run_tracking_study(cfg)
    rows = study.summary["distance_breakdown"]
    assert sum(r["runs"] for r in rows) == 40 and len(rows) == 4
    lows = [r["median_distance_m"][0] for r in rows]
    assert lows == sorted(lows)
    # RSSI information falls as 1/d^2: the bound of far tracks is larger.
    bounds = [r["sqrt_pcrlb_position_m"] for r in rows]
    assert bounds[-1] > bounds[0]
    # One recursion when the truth follows the filter's model: both bounds are one.
    assert study.true_bound is study.bound


def test_unknown_preset_is_an_input_error() -> None:
    with pytest.raises(InputError) as info:
        load_tracking_config(None, "paperish")
    assert info.value.field == "preset"
    assert set(TRACKING_PRESETS) == {"paper", "random-truth"}


def test_no_transient_above_the_late_level_has_no_convergence_time() -> None:
    T = 0.5
    t = T * np.arange(1, 201)
    flat = np.full(t.size, 5.0)  # as large at the start as at the end: nothing to time
    assert speed_convergence_time(t, flat, 2.0, 10.0, T) is None
