"""The paper preset (§5.1 as written) and the random-truth preset of the tracking study.

Acceptance of issue 12: at 100 realizations the paper preset's position RMSE lies within
±10 % of sqrt(PCRLB) under the estimator's model after the transient, at several seeds, and
the consistency verdicts (share of realizations passing, Wilson CI against 95 %) are the
same at seeds 1, 2 and 2016.
"""

import numpy as np
import pytest

from ugvnet.errors import InputError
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
