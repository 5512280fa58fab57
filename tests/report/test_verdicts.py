"""The four verdict levels on hand-made numbers (docs/experiments.md, "Verdict rules")."""

import math

import pytest
from scipy import stats

from ugvnet.report.stats import Estimate, wilson_interval
from ugvnet.report.verdicts import (
    DIFFERENT_SIZE,
    INCONCLUSIVE,
    NOT_REPRODUCED,
    REPRODUCED,
    NumericClaim,
    boolean_verdict,
    consistency_verdict,
    numeric_verdict,
    tracking_claims,
)

CLAIM = NumericClaim.approximately("PDR +8 %", 0.08)  # band [0.04, 0.12]
NAN = float("nan")


def est(value, low, high, n=40):
    return Estimate(value, low, high, n)


def test_band_is_half_the_claim_either_side() -> None:
    assert (CLAIM.band_low, CLAIM.band_high) == (pytest.approx(0.04), pytest.approx(0.12))
    assert CLAIM.direction == 1
    neg = NumericClaim.approximately("x", -0.05)
    assert neg.band_low < neg.band_high < 0 and neg.direction == -1


@pytest.mark.parametrize(
    ("measured", "verdict"),
    [
        (est(0.08, 0.06, 0.10), REPRODUCED),  # inside the band
        (est(0.04, 0.01, 0.07), REPRODUCED),  # on the band's lower edge
        (est(0.12, 0.09, 0.15), REPRODUCED),  # on the band's upper edge
        (est(0.1201, 0.10, 0.14), DIFFERENT_SIZE),  # just above the band
        (est(0.0399, 0.001, 0.08), DIFFERENT_SIZE),  # just below the band
        (est(0.143, 0.090, 0.197), DIFFERENT_SIZE),  # the quick campaign's +14.3 %
        (est(0.306, 0.050, 0.561), DIFFERENT_SIZE),  # interval overlaps, estimate far above
        (est(0.30, 0.20, 0.40), DIFFERENT_SIZE),  # far larger, interval clear of the band
        (est(0.01, 0.005, 0.02), DIFFERENT_SIZE),  # positive but clearly smaller
        (est(-0.10, -0.15, -0.05), NOT_REPRODUCED),  # opposite sign
        (est(-0.01, -0.02, -1e-9), NOT_REPRODUCED),  # opposite sign, just excludes zero
        (est(0.03, -0.05, 0.11), INCONCLUSIVE),  # contains zero and the claim
        (est(0.08, 0.0, 0.16), INCONCLUSIVE),  # touches zero: does not exclude it
        (est(0.0, -0.01, 0.01), INCONCLUSIVE),  # no effect either way
        (est(0.08, NAN, NAN, n=1), INCONCLUSIVE),  # no interval
        (est(NAN, NAN, NAN, n=0), INCONCLUSIVE),  # no estimate
    ],
)
def test_numeric_verdict_levels_and_band_edges(measured, verdict) -> None:
    assert numeric_verdict(CLAIM, measured) == verdict


def test_a_claimed_decrease_is_judged_on_the_negative_side() -> None:
    fewer = NumericClaim.approximately("5 % fewer", -0.05)  # band [-0.075, -0.025]
    assert numeric_verdict(fewer, est(-0.05, -0.07, -0.03)) == REPRODUCED
    assert numeric_verdict(fewer, est(-0.20, -0.25, -0.15)) == DIFFERENT_SIZE
    assert numeric_verdict(fewer, est(0.05, 0.03, 0.07)) == NOT_REPRODUCED


def test_one_sided_claim_of_an_increase() -> None:
    grows = NumericClaim("delay grows with N", 0.0, 1e-12, math.inf)
    assert numeric_verdict(grows, est(0.3, 0.1, 0.5)) == REPRODUCED
    assert numeric_verdict(grows, est(-0.3, -0.5, -0.1)) == NOT_REPRODUCED
    assert numeric_verdict(grows, est(0.1, -0.1, 0.3)) == INCONCLUSIVE


def test_a_band_across_zero_is_refused() -> None:
    with pytest.raises(ValueError):
        NumericClaim("no direction", 0.0, -0.1, 0.1)


def test_boolean_verdict() -> None:
    assert boolean_verdict(True) == REPRODUCED
    assert boolean_verdict(False) == NOT_REPRODUCED
    assert boolean_verdict(None) == INCONCLUSIVE


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (95, 100), (100, 100), (90, 100)])
def test_wilson_interval_matches_scipy(k, n) -> None:
    ours = wilson_interval(k, n)
    ref = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    assert ours.value == pytest.approx(k / n)
    assert (ours.low, ours.high) == (pytest.approx(ref.low), pytest.approx(ref.high))
    assert 0.0 <= ours.low <= ours.high <= 1.0


@pytest.mark.parametrize(
    ("passed", "runs", "verdict"),
    [
        (100, 100, REPRODUCED),
        (95, 100, REPRODUCED),
        (91, 100, REPRODUCED),  # Wilson upper 0.952: still compatible with 95 %
        (90, 100, NOT_REPRODUCED),  # Wilson upper 0.945: the edge at 100 realizations
        (0, 100, NOT_REPRODUCED),
        (18, 20, REPRODUCED),  # 90 % of 20: the wide interval (upper 0.97) reaches 95 %
        (0, 0, INCONCLUSIVE),
    ],
)
def test_consistency_verdict_against_the_nominal_rate(passed, runs, verdict) -> None:
    assert consistency_verdict(passed, runs).verdict == verdict


def _summary(ratio_pos, ratio_vel, t_conv, within, checks):
    return {
        "runs": 100,
        "estimators": {
            "ekf": {
                "speed_convergence_time_s": t_conv,
                "within_two_sigma_prior": {"position": within, "velocity": 0.95},
                "rmse_over_sqrt_bound": {
                    "estimator_model": {"position": ratio_pos, "velocity": ratio_vel}
                },
                "realization_checks": {
                    k: {"passed": v, "runs": 100, "rule": "r"} for k, v in checks.items()
                },
            }
        },
    }


def test_tracking_claims_follow_their_criteria() -> None:
    checks = {"zero_mean": 96, "whiteness": 100, "wssr": 80, "nees": 0, "nis": 99}
    rows = {c.claim: c for c in tracking_claims(_summary(1.09, 0.6, 17.5, 0.94, checks), "paper")}
    assert rows["velocity errors settle after the transient"].verdict == REPRODUCED
    assert rows["errors lie within the two-sigma bounds"].verdict == REPRODUCED
    assert rows["position RMSE reaches sqrt(PCRLB) of the estimator's model"].verdict == (
        REPRODUCED
    )
    assert rows["the innovations satisfy the zero-mean test"].verdict == REPRODUCED
    assert rows["the WSSR never exceeds its threshold"].verdict == NOT_REPRODUCED
    assert rows["(beyond the paper) the EKF is consistent by NEES"].verdict == NOT_REPRODUCED
    assert all("preset paper" in c.source for c in rows.values())

    worse = {c.claim: c for c in tracking_claims(_summary(1.11, 2.5, None, 0.89, checks), "x")}
    assert worse["velocity errors settle after the transient"].verdict == INCONCLUSIVE
    assert worse["errors lie within the two-sigma bounds"].verdict == NOT_REPRODUCED
    assert worse["position RMSE reaches sqrt(PCRLB) of the estimator's model"].verdict == (
        NOT_REPRODUCED
    )
    assert worse["RMSE converges toward the PCRLB with an acceptable offset"].verdict == (
        NOT_REPRODUCED
    )
