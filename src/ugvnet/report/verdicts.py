"""Verdicts and the paper's claims: every criterion the report judges by, in one place.

Numeric claims (docs/experiments.md, "Verdict rules"): a claim is a target ``c`` with a
tolerance band ``[band_low, band_high]`` on one side of zero ("approximately 8 %": ±50 % of
c). A measured value with its 95 % interval [low, high] gets one of four levels, in order:

* **inconclusive** - no finite estimate or interval, or the interval contains zero;
* **not reproduced** - the interval lies on the other side of zero (it excludes the claimed
  direction);
* **reproduced** - the point estimate lies inside the band (the interval then overlaps it);
* **same direction, different size** - the interval excludes zero on the claimed side but
  the point estimate lies outside the band.

Pass/fail claims (a tracking criterion) are *reproduced* when the criterion holds,
*not reproduced* when not, *inconclusive* when the number could not be measured.

Consistency claims ("the innovations are zero-mean", ...) are judged on the share of
realizations that pass the test on their own: realizations are independent, so the count is
binomial; the claim is *reproduced* when the Wilson 95 % interval of that share reaches the
nominal 95 % (the pass rate is compatible with a consistent filter), *not reproduced* when the
whole interval lies below it. A verdict from 100 binomial trials does not hinge on one test's
p-value at one seed, which is what made the pooled tests flip between seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ugvnet.report.stats import Estimate, wilson_interval

REPRODUCED = "reproduced"
DIFFERENT_SIZE = "same direction, different size"
NOT_REPRODUCED = "not reproduced"
INCONCLUSIVE = "inconclusive"
#: Every level, best first.
LEVELS = (REPRODUCED, DIFFERENT_SIZE, NOT_REPRODUCED, INCONCLUSIVE)

#: The nominal pass rate of a consistency test on one realization.
NOMINAL_PASS_RATE = 0.95


@dataclass(frozen=True)
class NumericClaim:
    """A claimed value with its tolerance band (same units as the measurement); the band
    lies on one side of zero, which gives the claimed direction."""

    text: str
    value: float
    band_low: float
    band_high: float

    def __post_init__(self) -> None:
        if not (self.band_low <= self.band_high) or self.band_low < 0 < self.band_high:
            raise ValueError("a claim band is an ordered interval on one side of zero")
        if self.band_low == 0 == self.band_high:
            raise ValueError("a claim band must not be {0}: it has no direction")

    @property
    def direction(self) -> int:
        """+1 for a claimed increase, -1 for a decrease."""
        return 1 if self.band_high > 0 else -1

    @classmethod
    def approximately(cls, text: str, value: float, tolerance: float = 0.5) -> NumericClaim:
        """ "approximately ``value``": band ``value * (1 ± tolerance)``."""
        lo, hi = sorted((value * (1 - tolerance), value * (1 + tolerance)))
        return cls(text, value, lo, hi)


def numeric_verdict(claim: NumericClaim, measured: Estimate) -> str:
    """Level of ``measured`` (value + CI) against ``claim`` by the rule above."""
    if not measured.finite or measured.low <= 0.0 <= measured.high:
        return INCONCLUSIVE
    side = 1 if measured.low > 0 else -1  # the interval excludes zero on this side
    if side != claim.direction:
        return NOT_REPRODUCED
    if claim.band_low <= measured.value <= claim.band_high:
        return REPRODUCED
    return DIFFERENT_SIZE


def boolean_verdict(holds: bool | None) -> str:
    """Level of a pass/fail criterion (None: could not be measured)."""
    if holds is None:
        return INCONCLUSIVE
    return REPRODUCED if holds else NOT_REPRODUCED


@dataclass(frozen=True)
class ConsistencyVerdict:
    """Share of realizations passing a test, its Wilson 95 % interval, and the level."""

    passed: int
    runs: int
    fraction: float
    low: float
    high: float
    verdict: str


def consistency_verdict(
    passed: int, runs: int, nominal: float = NOMINAL_PASS_RATE
) -> ConsistencyVerdict:
    """Judge ``passed`` of ``runs`` independent realizations against ``nominal``."""
    if runs < 1:
        nan = float("nan")
        return ConsistencyVerdict(passed, runs, nan, nan, nan, INCONCLUSIVE)
    est = wilson_interval(passed, runs)
    verdict = REPRODUCED if est.high >= nominal else NOT_REPRODUCED
    return ConsistencyVerdict(passed, runs, est.value, est.low, est.high, verdict)


@dataclass(frozen=True)
class ClaimResult:
    """One row of the claims table: the paper's words and number, ours, the level."""

    claim: str
    paper: str
    measured: str
    verdict: str
    note: str = ""
    source: str = ""


# --------------------------------------------------------------------------- §5.2.2
#: "On average, the PDR increases by approximately 8 % when using AODV-LocPred".
PAPER_PDR_GAIN = 0.08
#: "On average, the AODV-RWP has lower delay costs (approximately 5 % lower)".
PAPER_DELAY_GAIN = 0.05
PDR_CLAIM = NumericClaim.approximately("PDR +8 % with LocPred", PAPER_PDR_GAIN)
DELAY_CLAIM = NumericClaim.approximately("delay +5 % with LocPred", PAPER_DELAY_GAIN)
#: "as network size increases ... the delay will also increase": any increase.
DELAY_GROWS_CLAIM = NumericClaim("delay grows with N", 0.0, 1e-12, float("inf"))

# --------------------------------------------------------------------------- §5.1
#: "The initial velocity errors settle after about 40 seconds": at most 60 s.
SETTLE_MAX_S = 60.0
#: "lie within the two sigma-bounds": at least 90 % of the prior errors (95.4 % expected).
WITHIN_TWO_SIGMA_MIN = 0.90
#: "converged nicely toward the bounds with acceptable offsets": RMSE <= 2 sqrt(PCRLB).
ACCEPTABLE_OFFSET_MAX = 2.0
#: Our acceptance of the paper preset: position RMSE within ±10 % of sqrt(PCRLB).
NEAR_BOUND_TOLERANCE = 0.10

#: (summary key, the paper's words, section) of the consistency claims.
CONSISTENCY_CLAIMS = (
    (
        "zero_mean",
        "the innovations satisfy the zero-mean test",
        "'The innovations were tested and shown to satisfy the zero-mean and whiteness "
        "tests' (§5.1.2)",
    ),
    (
        "whiteness",
        "the innovations satisfy the whiteness test",
        "(the same sentence of §5.1.2)",
    ),
    (
        "wssr",
        "the WSSR never exceeds its threshold",
        "'It was shown that the WSSR never exceeded the WSSR threshold' (§5.1.2)",
    ),
    ("nees", "(beyond the paper) the EKF is consistent by NEES", "not in the paper"),
    ("nis", "(beyond the paper) the EKF is consistent by NIS", "not in the paper"),
)


def fmt_number(value: Any, digits: int = 3) -> str:
    """A number for a table; "–" when there is none."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    if isinstance(value, bool | str):
        return str(value)
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def tracking_claims(
    summary: dict[str, Any], preset: str, estimator: str = "ekf"
) -> list[ClaimResult]:
    """The §5.1 claims judged on a tracking study's summary (``preset`` names the study
    in each row, so a reader knows which setting a verdict uses)."""
    source = f"tracking, preset {preset}, {summary.get('runs', '?')} realizations"
    est = summary.get("estimators", {}).get(estimator)
    if est is None:
        return [
            ClaimResult(
                "EKF tracking claims (§5.1)",
                "§5.1",
                "–",
                INCONCLUSIVE,
                f"estimator {estimator!r} was not run",
                source,
            )
        ]
    rows: list[ClaimResult] = []
    t = est.get("speed_convergence_time_s")
    rows.append(
        ClaimResult(
            "velocity errors settle after the transient",
            "'The initial velocity errors settle after about 40 seconds' (§5.1.1)",
            f"{fmt_number(t)} s",
            boolean_verdict(None if t is None else t <= SETTLE_MAX_S),
            f"speed RMSE stays below 2x its late level for 10 s; 'about 40 s' read as "
            f"<= {SETTLE_MAX_S:g} s" + ("; no transient above the late level" if t is None else ""),
            source,
        )
    )
    two = est.get("within_two_sigma_prior", {})
    worst = min(two.values()) if two else None
    rows.append(
        ClaimResult(
            "errors lie within the two-sigma bounds",
            "'lie within the two sigma-bounds' (§5.1.1, Fig. 6)",
            f"{fmt_number(100 * worst if worst is not None else None)} % (worst state group)",
            boolean_verdict(None if worst is None else worst >= WITHIN_TWO_SIGMA_MIN),
            f"share of prior errors within ±2 sigma; >= {WITHIN_TWO_SIGMA_MIN:.0%} "
            "(95.4 % expected)",
            source,
        )
    )
    ratios = est.get("rmse_over_sqrt_bound", {}).get("estimator_model", {})
    pos, vel = ratios.get("position"), ratios.get("velocity")
    offset_ok = None if pos is None or vel is None else max(pos, vel) <= ACCEPTABLE_OFFSET_MAX
    rows.append(
        ClaimResult(
            "RMSE converges toward the PCRLB with an acceptable offset",
            "'converged nicely toward the bounds with acceptable offsets' (§5.1.2)",
            f"RMSE / sqrt(PCRLB): position {fmt_number(pos)}, velocity {fmt_number(vel)}",
            boolean_verdict(offset_ok),
            "bound under the estimator's model (sigma_w = 0.5, §3.4); acceptable offset "
            f"read as <= {ACCEPTABLE_OFFSET_MAX:g}x",
            source,
        )
    )
    near = None if pos is None else abs(pos - 1.0) <= NEAR_BOUND_TOLERANCE
    rows.append(
        ClaimResult(
            "position RMSE reaches sqrt(PCRLB) of the estimator's model",
            "(our acceptance test; the paper gives no number)",
            f"RMSE / sqrt(PCRLB) = {fmt_number(pos)}",
            boolean_verdict(near),
            f"within ±{NEAR_BOUND_TOLERANCE:.0%} after the transient",
            source,
        )
    )
    checks = est.get("realization_checks", {})
    for key, text, paper in CONSISTENCY_CLAIMS:
        c = checks.get(key)
        if c is None:
            rows.append(ClaimResult(text, paper, "–", INCONCLUSIVE, "not computed", source))
            continue
        v = consistency_verdict(c["passed"], c["runs"])
        rows.append(
            ClaimResult(
                text,
                paper,
                f"{v.passed}/{v.runs} realizations pass: {100 * v.fraction:.0f} % "
                f"[{100 * v.low:.0f}, {100 * v.high:.0f}] (Wilson 95 %)",
                v.verdict,
                f"nominal {NOMINAL_PASS_RATE:.0%}; a realization passes when {c['rule']}",
                source,
            )
        )
    return rows
