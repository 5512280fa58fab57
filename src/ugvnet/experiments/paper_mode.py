r"""The LocPred source of the paper's §5.2.1 experiment ("paper" mode).

§5.2.1: "we build only one Gauss-Markov Model and one EKF for this single node that has a
single spatial trajectory and use it in all the experiments ... we use the single estimated
node position corresponding to a manually-chosen time sample k_c at which the EKF has
converged". Our reading (docs/experiments.md):

* one Gauss-Markov trajectory (Eq. 1-3, the §5.1 parameters: T = 0.5 s, alpha = 0.6,
  sigma_w = 0.5 m/s^2, Vmax = 45 m/s, Markov commands), started at the centre of the network
  area at 45 m/s and reflected at the area's edges so it stays inside the network;
* RSSI (Eq. 5: z0 = 90, eta = 3, sigma_v = 4 dB) from the same base-station grid the
  on-board localization uses by default (:func:`ugvnet.sensing.layouts.grid_layout` with
  the localization service's spacing: 12 stations over 2000 m x 1500 m);
* the EKF with the command unknown to the filter (what a real UGV tracked from outside
  faces), x(0|0) = truth + an error drawn from P(0|0) of Eq. 10;
* the source position is the posterior estimate at k_c = ``converged_time_s`` / T, clipped
  into the area (a node cannot be placed outside the simulated region).

Everything is drawn from one generator seeded from the campaign seed (stream
``STREAM_TRACKING``), so every run of the campaign sees the same source position.
"""

from __future__ import annotations

import numpy as np

from ugvnet.experiments.config import CampaignConfig

#: P(0|0) of Eq. 10: diag(400^2, 15^2, 5^2, 400^2, 15^2, 5^2).
P0_EQ10 = np.diag([400.0**2, 15.0**2, 5.0**2, 400.0**2, 15.0**2, 5.0**2])


def ekf_source_position(campaign: CampaignConfig) -> tuple[float, float]:
    """(x, y) in metres: the EKF position estimate at the converged sample k_c."""
    estimate, _truth, _sigma = ekf_source_fix(campaign)
    return estimate


def ekf_source_fix(
    campaign: CampaignConfig,
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """(estimate (x, y) m clipped into the area, true (x, y) m, posterior position std m)
    at the converged sample k_c of the one Gauss-Markov trajectory."""
    from ugvnet.estimation.ekf import ExtendedKalmanFilter
    from ugvnet.estimation.models import gauss_markov_transition
    from ugvnet.experiments.seeds import STREAM_TRACKING, derive_seed
    from ugvnet.mobility.gauss_markov import GaussMarkovModel
    from ugvnet.netsim.localization import LocalizationParams
    from ugvnet.sensing.layouts import grid_layout
    from ugvnet.sensing.rssi import RssiSensor

    rng = np.random.default_rng(derive_seed(campaign.seed, STREAM_TRACKING))
    width_m, height_m = campaign.base.area.width_m, campaign.base.area.height_m
    model = GaussMarkovModel(
        T=0.5, alpha=0.6, sigma_w=0.5, vmax=45.0, area=(0.0, width_m, 0.0, height_m)
    )
    steps = model.steps_for(campaign.paper.trajectory_s)
    heading = rng.uniform(0.0, 2.0 * np.pi)
    x0 = np.array(
        [width_m / 2, 45.0 * np.cos(heading), 0.0, height_m / 2, 45.0 * np.sin(heading), 0.0]
    )
    truth = model.simulate(rng, runs=1, steps=steps, x0=x0)
    stations = grid_layout((0.0, width_m, 0.0, height_m), LocalizationParams().spacing_m)
    sensor = RssiSensor.create(stations, z0_db=90.0, eta=3.0, sigma_v_db=4.0)
    z = sensor.measure(rng, truth.states[:, 1:])
    x_hat0 = x0 + rng.multivariate_normal(np.zeros(6), P0_EQ10)
    ekf = ExtendedKalmanFilter(gauss_markov_transition(model, "unknown"), sensor)
    result = ekf.run(z, x_hat0, P0_EQ10)
    k_c = min(int(round(campaign.paper.converged_time_s / model.T)), steps) - 1
    est = result.x_post[0, k_c]
    true = truth.states[0, k_c + 1]
    P = result.P_post[0, k_c]
    sigma_m = float(np.sqrt(P[0, 0] + P[3, 3]))
    estimate = (float(np.clip(est[0], 0.0, width_m)), float(np.clip(est[3], 0.0, height_m)))
    return estimate, (float(true[0]), float(true[3])), sigma_m
