import numpy as np

from ugvnet.experiments.config import build_campaign
from ugvnet.experiments.expand import expand
from ugvnet.experiments.paper_mode import ekf_source_fix, ekf_source_position


def test_source_is_the_converged_ekf_estimate_of_one_trajectory() -> None:
    campaign = build_campaign({"mode": "paper", "seed": 9})
    estimate, truth, sigma_m = ekf_source_fix(campaign)
    assert ekf_source_fix(campaign) == (estimate, truth, sigma_m)  # same seed, same fix
    assert 0 <= estimate[0] <= 2000 and 0 <= estimate[1] <= 1500
    # Converged: far below the 400 m prior of Eq. 10, and consistent with its covariance.
    error = np.hypot(estimate[0] - truth[0], estimate[1] - truth[1])
    assert sigma_m < 100.0
    assert error < 4.0 * sigma_m
    other = ekf_source_position(build_campaign({"mode": "paper", "seed": 10}))
    assert other != estimate


def test_expansion_uses_the_same_source_for_every_locpred_run() -> None:
    campaign = build_campaign(
        {
            "mode": "paper",
            "seed": 9,
            "sweep": {
                "nodes": [10, 20],
                "protocol.name": ["aodv", "locpred", "locpred-let"],
                "distributions": 2,
                "pairs": 2,
            },
        }
    )
    estimate = ekf_source_position(campaign)
    pinned = {r.pinned[0] for r in expand(campaign) if r.protocol != "aodv"}
    assert {(p.x_m, p.y_m) for p in pinned} == {estimate}
