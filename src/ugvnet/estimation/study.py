"""The §5.1 tracking study: Monte Carlo truth, RSSI measurements, every registered estimator
on identical data, all §3.4 indices, NEES/NIS and the PCRLB.

Data flow: :class:`~ugvnet.estimation.config.TrackingConfig` -> true trajectories
(:class:`~ugvnet.mobility.gauss_markov.GaussMarkovModel`) -> RSSI measurements
(:class:`~ugvnet.sensing.rssi.RssiSensor`) -> estimators (by name from
:mod:`ugvnet.estimation.registry`) -> indices -> :class:`TrackingStudy`.

Randomness: one seed. Independent streams ``default_rng([seed, stream])`` for the initial
states (0), the true motion (1) and the measurements (2); estimator ``name`` gets
``default_rng([seed, 1000 + crc32(name)])``, so adding an estimator changes nobody else's
numbers. The true initial state of each realization is drawn from N(x(0|0), P(0|0)) (the
prior the filter is told; a consistent filter needs the truth to be a draw from it), unless
``truth_x0 = "estimate"``. Wall-clock cost per step is measured for the report but is not
part of any array.

Two PCRLBs are computed along the true trajectories (§3.4: the bound is "the best possible
theoretical covariance that is attainable under the assumptions used to derive the
estimator"): ``estimator_model`` with the filter's process noise sigma_w, and
``true_model`` with the truth's (``truth_sigma_w``). They coincide when the two agree (the
``random-truth`` preset); on the ``paper`` preset (noise-free truth) the true model's bound
is far smaller, because a noise-free velocity is learnable without limit.
"""

from __future__ import annotations

import dataclasses
import json
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ugvnet.errors import require
from ugvnet.estimation import indices as ix
from ugvnet.estimation import registry
from ugvnet.estimation.base import FilterResult
from ugvnet.estimation.config import TrackingConfig
from ugvnet.estimation.models import gauss_markov_transition
from ugvnet.estimation.pcrlb import Pcrlb, pcrlb
from ugvnet.mobility.gauss_markov import (
    ACC_IDX,
    POS_IDX,
    VEL_IDX,
    GaussMarkovModel,
    MarkovCommand,
    section51_schedule,
)
from ugvnet.sensing.layouts import default_tracking_layout, tracking_layout
from ugvnet.sensing.rssi import RssiSensor

STATE_NAMES = ("x", "vx", "ax", "y", "vy", "ay")
STATE_UNITS = ("m", "m/s", "m/s^2", "m", "m/s", "m/s^2")


@dataclass(frozen=True)
class EstimatorOutcome:
    """One estimator's outputs and indices on the study's data.

    result: the filter outputs (R, K, ...). elapsed_s: wall time of the run (cost only).
    rmse_prior, rmse_post: RMSE of every state over realizations (K, 6) for x(k|k-1) and
    x(k|k). position_rmse, velocity_rmse, speed_rmse: (K,) from x(k|k). The tests cover
    the steps after the transient.
    """

    name: str
    result: FilterResult
    elapsed_s: float
    zero_mean: ix.ZeroMeanTest
    whiteness: ix.WhitenessTest
    wssr: ix.WssrTest
    nees: ix.ChiSquareBandTest
    nis: ix.ChiSquareBandTest
    rmse_prior: np.ndarray
    rmse_post: np.ndarray
    position_rmse: np.ndarray
    velocity_rmse: np.ndarray
    speed_rmse: np.ndarray
    summary: dict[str, Any]


@dataclass(frozen=True)
class TrackingStudy:
    """Everything the study computed.

    times_s: measurement times (k+1) T, (K,). truth: true states (R, K+1, 6), truth[:, 0] =
    x_0. commands: (R, K, 2) m/s^2. measurements: RSSI (R, K, M) dB, NaN = missed.
    stations: (M, 2) m. bound: the PCRLB along the true trajectories under the estimator's
    model (its sigma_w); true_bound: the same under the true model (the truth's sigma_w).
    outcomes: per estimator, in the configured order. summary: every reported number
    (JSON-ready).
    """

    config: TrackingConfig
    times_s: np.ndarray
    truth: np.ndarray
    commands: np.ndarray
    measurements: np.ndarray
    stations: np.ndarray
    bound: Pcrlb
    true_bound: Pcrlb
    outcomes: dict[str, EstimatorOutcome]
    summary: dict[str, Any]

    @property
    def transient_index(self) -> int:
        """First step index k with time >= transient_s."""
        return int(np.searchsorted(self.times_s, self.config.transient_s - 1e-9))


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, stream])


def estimator_rng(seed: int, name: str) -> np.random.Generator:
    """The estimator's own stream, independent of the others' names."""
    return _rng(seed, 1000 + zlib.crc32(name.encode()))


def build_models(config: TrackingConfig) -> tuple[GaussMarkovModel, GaussMarkovModel, RssiSensor]:
    """(truth motion model, filter motion model, sensor) for the configuration."""
    chain = MarkovCommand.uniform_switching(config.command_levels, config.p_stay)
    common: dict[str, Any] = dict(
        T=config.period_s,
        alpha=config.alpha,
        vmax=config.vmax_mps,
        area=config.area_m,
        command=chain,
    )
    truth_sw = config.sigma_w if config.truth_sigma_w is None else config.truth_sigma_w
    truth_model = GaussMarkovModel(sigma_w=truth_sw, **common)
    filter_model = GaussMarkovModel(sigma_w=config.sigma_w, **common)
    sensor = RssiSensor.create(
        station_coordinates(config),
        np.asarray(config.z0_db, dtype=float),
        eta=config.eta,
        sigma_v_db=config.sigma_v_db,
        p_miss=config.p_miss,
        min_distance_m=config.min_distance_m,
    )
    return truth_model, filter_model, sensor


def station_coordinates(config: TrackingConfig) -> np.ndarray:
    """Base stations (M, 2) in metres: a named layout or the configured coordinates."""
    if isinstance(config.stations, str):
        count = 7 if config.stations == "default" else int(config.stations.split("-")[1])
        return default_tracking_layout(count)
    return tracking_layout(config.stations, "stations")


def simulate_truth(
    config: TrackingConfig, truth_model: GaussMarkovModel, sensor: RssiSensor
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True states (R, K+1, 6), commands (R, K, 2) and measurements (R, K, M)."""
    R, K = config.runs, config.steps
    x0_hat = np.asarray(config.x0_hat, dtype=float)
    P0 = np.asarray(config.P0, dtype=float)
    if config.truth_x0 == "sampled":
        x0 = _rng(config.seed, 0).multivariate_normal(x0_hat, P0, size=R, method="cholesky")
    else:
        x0 = np.broadcast_to(x0_hat, (R, 6)).copy()
    if config.command_process == "scripted":
        schedule = section51_schedule(
            tuple(config.turn_times_s),
            tuple(config.turn_levels),  # (v, omega) pairs, tuples already (Point)
            config.turn_duration_s,
        )
        traj = truth_model.simulate(_rng(config.seed, 1), R, K, x0, schedule)
    else:
        traj = truth_model.simulate(_rng(config.seed, 1), R, K, x0)
    z = sensor.measure(_rng(config.seed, 2), traj.states[:, 1:])
    return traj.states, traj.commands, z


def speed_convergence_time(
    times_s: np.ndarray, speed_rmse: np.ndarray, factor: float, dwell_s: float, T: float
) -> float | None:
    """First time after which the speed RMSE stays below ``factor`` x its late level for
    ``dwell_s`` seconds; the late level is the median over the second half of the run.

    None if that never happens, and None when the RMSE is below that level from the first
    step on: then there is no transient above the late level to time (a filter whose late
    error is as large as its initial one, e.g. on the random-command track), and reporting
    the first step T as a "convergence time" would be meaningless."""
    level = float(np.median(speed_rmse[len(speed_rmse) // 2 :]))
    below = speed_rmse <= factor * level
    dwell = max(int(round(dwell_s / T)), 0) + 1
    if len(below) < dwell:
        return None
    run = np.convolve(below.astype(int), np.ones(dwell, dtype=int), mode="valid")
    hits = np.flatnonzero(run == dwell)
    if not hits.size or hits[0] == 0:
        return None
    return float(times_s[hits[0]])


def _within_two_sigma(err: np.ndarray, P: np.ndarray, idx: tuple[int, ...]) -> float:
    sd = np.sqrt(np.diagonal(P, axis1=-2, axis2=-1))
    return float(np.mean(np.abs(err[..., list(idx)]) <= 2.0 * sd[..., list(idx)]))


def _after(values: np.ndarray, k0: int) -> float:
    """sqrt of the time average of squared values (MSE-like) from step k0 on."""
    return float(np.sqrt(np.mean(values[k0:] ** 2)))


def _evaluate(
    name: str,
    result: FilterResult,
    elapsed_s: float,
    truth: np.ndarray,
    times_s: np.ndarray,
    bound_stds: dict[str, np.ndarray],
    config: TrackingConfig,
    k0: int,
) -> EstimatorOutcome:
    err_prior = truth[:, 1:] - result.x_prior
    err_post = truth[:, 1:] - result.x_post
    w = slice(k0, None)
    innov, S = result.innovations[:, w], result.S[:, w]
    e = ix.standardized_innovations(innov, S)
    conf, tol = config.confidence, config.max_outside_fraction
    zero_mean = ix.zero_mean_test(e, conf)
    whiteness = ix.whiteness_test(e, conf)
    wssr = ix.wssr_test(innov, S, config.wssr_window, conf)
    nees = ix.nees_test(err_post[:, w], result.P_post[:, w], conf, tol)
    nis = ix.nis_test(innov, S, conf, tol)
    rmse_prior = ix.rmse(err_prior)
    rmse_post = ix.rmse(err_post)
    pos = ix.combined_rmse(err_post, POS_IDX)
    vel = ix.combined_rmse(err_post, VEL_IDX)
    acc = ix.combined_rmse(err_post, ACC_IDX)
    speed_err = np.hypot(result.x_post[..., 1], result.x_post[..., 4]) - np.hypot(
        truth[:, 1:, 1], truth[:, 1:, 4]
    )
    speed = np.sqrt(np.mean(speed_err**2, axis=0))
    t_conv = speed_convergence_time(
        times_s, speed, config.convergence_factor, config.convergence_dwell_s, config.period_s
    )
    R, K = result.x_post.shape[:2]
    summary: dict[str, Any] = {
        "zero_mean": [
            {
                "component": f"station {i + 1}",
                "statistic": float(zero_mean.statistic[i]),
                "bound": float(zero_mean.bound[i]),
                "passed": bool(zero_mean.passed[i]),
                "realization_pass_fraction": float(zero_mean.realization_pass_fraction[i]),
            }
            for i in range(e.shape[-1])
        ],
        "whiteness": [
            {
                "component": f"station {i + 1}",
                "fraction_outside": float(whiteness.fraction_outside[i]),
                "bound": float(whiteness.bound[i]),
                "max_outside_fraction": whiteness.max_outside_fraction,
                "passed": bool(whiteness.passed[i]),
                "realization_pass_fraction": float(whiteness.realization_pass_fraction[i]),
            }
            for i in range(e.shape[-1])
        ],
        "wssr": {
            "window_steps": wssr.window,
            "statistic_max_wssr_over_threshold": wssr.statistic,
            "bound": wssr.bound,
            "passed": wssr.passed,
            "max_mean_wssr": float(wssr.mean_wssr.max()),
            "simultaneous_threshold_at_max": float(
                wssr.simultaneous_threshold[int(np.argmax(wssr.mean_wssr))]
            ),
            "fraction_above_pointwise_threshold": wssr.fraction_above,
            "realization_pass_fraction": wssr.realization_pass_fraction,
        },
        "nees": _band_summary(nees),
        "nis": _band_summary(nis),
        "rmse_after_convergence": {
            "position_m": _after(pos, k0),
            "velocity_mps": _after(vel, k0),
            "acceleration_mps2": _after(acc, k0),
            "per_state": {n: _after(rmse_post[:, i], k0) for i, n in enumerate(STATE_NAMES)},
        },
        "within_two_sigma_prior": {
            "position": _within_two_sigma(err_prior[:, w], result.P_prior[:, w], POS_IDX),
            "velocity": _within_two_sigma(err_prior[:, w], result.P_prior[:, w], VEL_IDX),
            "acceleration": _within_two_sigma(err_prior[:, w], result.P_prior[:, w], ACC_IDX),
        },
        "speed_convergence_time_s": t_conv,
        "cost_per_step_us": 1e6 * elapsed_s / (R * K),
        "elapsed_s": elapsed_s,
    }
    rs = summary["rmse_after_convergence"]
    summary["rmse_over_sqrt_bound"] = {}
    for bound_name, std in bound_stds.items():
        bs = bound_after_convergence(std, k0)
        ratios = {n: rs["per_state"][n] / bs["per_state"][n] for n in STATE_NAMES}
        ratios["position"] = rs["position_m"] / bs["position_m"]
        ratios["velocity"] = rs["velocity_mps"] / bs["velocity_mps"]
        summary["rmse_over_sqrt_bound"][bound_name] = ratios
    summary["realization_checks"] = realization_checks(e, whiteness, wssr, nees, nis, conf)
    return EstimatorOutcome(
        name=name,
        result=result,
        elapsed_s=elapsed_s,
        zero_mean=zero_mean,
        whiteness=whiteness,
        wssr=wssr,
        nees=nees,
        nis=nis,
        rmse_prior=rmse_prior,
        rmse_post=rmse_post,
        position_rmse=pos,
        velocity_rmse=vel,
        speed_rmse=speed,
        summary=summary,
    )


def _band_summary(t: ix.ChiSquareBandTest) -> dict[str, Any]:
    return {
        "time_average": t.time_average,
        "expected": float(np.mean(t.expected)),
        "lower_median": float(np.median(t.lower)),
        "upper_median": float(np.median(t.upper)),
        "fraction_above": t.fraction_above,
        "fraction_below": t.fraction_below,
        "fraction_outside": t.fraction_outside,
        "max_outside_fraction": t.max_outside_fraction,
        "passed": t.passed,
    }


def bound_after_convergence(std: np.ndarray, k0: int) -> dict[str, Any]:
    """sqrt(PCRLB) after the transient from the bound's std (K, 6): position and velocity
    combine x and y; per state in STATE_NAMES order. Metres, m/s, m/s^2."""

    def pair(idx: tuple[int, ...]) -> np.ndarray:
        return np.sqrt(std[:, idx[0]] ** 2 + std[:, idx[1]] ** 2)

    return {
        "position_m": _after(pair(POS_IDX), k0),
        "velocity_mps": _after(pair(VEL_IDX), k0),
        "acceleration_mps2": _after(pair(ACC_IDX), k0),
        "per_state": {n: _after(std[:, i], k0) for i, n in enumerate(STATE_NAMES)},
    }


#: How each consistency test decides one realization (the report compares the share of
#: realizations that pass with the nominal 95 %).
REALIZATION_RULES = {
    "zero_mean": "every station's innovation mean lies inside its Bonferroni (95 %/m) bound",
    "whiteness": "every station is white (< 5 % of lags outside ±z/sqrt(N), z at 95 %/m)",
    "wssr": "its WSSR stays below its simultaneous 95 % threshold in every window",
    "nees": "at most 10 % of its steps have NEES outside the pointwise 95 % chi²(6) interval",
    "nis": "at most 10 % of its steps have NIS outside the pointwise 95 % chi²(m) interval",
}


def realization_checks(
    e: np.ndarray,
    whiteness: ix.WhitenessTest,
    wssr: ix.WssrTest,
    nees: ix.ChiSquareBandTest,
    nis: ix.ChiSquareBandTest,
    confidence: float,
) -> dict[str, dict[str, Any]]:
    """Per test, how many realizations pass on their own, each judged at a family-wise
    ``confidence`` (95 %): the per-station zero-mean and whiteness tests at the Bonferroni
    level 1 - (1 - confidence)/m, so a consistent filter passes a realization with
    probability >= confidence. Realizations are independent, so the count is binomial.

    e: standardised innovations after the transient (R, K, m); ``whiteness`` gives the lag
    tolerance. The WSSR, NEES and NIS per-realization verdicts come with their tests.
    """
    m = e.shape[-1]
    family = 1.0 - (1.0 - confidence) / m
    passed = {
        "zero_mean": ix.zero_mean_test(e, family).realization_passed.all(axis=1),
        "whiteness": ix.whiteness_test(
            e, family, whiteness.max_outside_fraction
        ).realization_passed.all(axis=1),
        "wssr": wssr.realization_passed,
        "nees": nees.realization_passed,
        "nis": nis.realization_passed,
    }
    return {
        name: {
            "passed": int(np.sum(flags)),
            "runs": int(flags.size),
            "rule": REALIZATION_RULES[name],
        }
        for name, flags in passed.items()
    }


def distance_breakdown(
    study_truth: np.ndarray,
    stations: np.ndarray,
    k0: int,
    outcomes: dict[str, EstimatorOutcome],
    bound_of: Any,
    bins: int = 4,
) -> list[dict[str, Any]]:
    """Position RMSE against sqrt(PCRLB) for realizations grouped by how close their track
    passes to the stations (quartiles of the median nearest-station distance after the
    transient). ``bound_of(indices)`` returns the estimator-model bound std (K, 6) of those
    realizations: the PCRLB is an average over trajectories, so each group gets its own.
    """
    pos = study_truth[:, 1 + k0 :][..., [POS_IDX[0], POS_IDX[1]]]  # (R, K', 2)
    dist = np.linalg.norm(pos[:, :, None, :] - stations[None, None], axis=-1).min(axis=-1)
    median = np.median(dist, axis=1)  # (R,)
    edges = np.quantile(median, np.linspace(0.0, 1.0, bins + 1))
    group = np.clip(np.searchsorted(edges, median, side="right") - 1, 0, bins - 1)
    rows = []
    for b in range(bins):
        idx = np.flatnonzero(group == b)
        if idx.size == 0:
            continue
        bound = bound_after_convergence(bound_of(idx), k0)
        row: dict[str, Any] = {
            "median_distance_m": [float(edges[b]), float(edges[b + 1])],
            "runs": int(idx.size),
            "sqrt_pcrlb_position_m": bound["position_m"],
            "rmse_position_m": {},
        }
        for name, o in outcomes.items():
            err = study_truth[idx, 1:] - o.result.x_post[idx]
            row["rmse_position_m"][name] = _after(ix.combined_rmse(err, POS_IDX), k0)
        rows.append(row)
    return rows


def run_tracking_study(
    config: TrackingConfig, on_phase: Callable[[str], None] | None = None
) -> TrackingStudy:
    """Run the study of ``config``: truth, measurements, every estimator, every index.

    ``on_phase`` (optional) is told each phase as it starts (for progress displays)."""
    phase = on_phase or (lambda _text: None)
    K = config.steps
    times_s = config.period_s * np.arange(1, K + 1)
    k0 = int(np.searchsorted(times_s, config.transient_s - 1e-9))
    require(
        K - k0 >= max(config.wssr_window, 2),
        "transient_s",
        config.transient_s,
        f"a transient that leaves at least max(wssr_window, 2) = {max(config.wssr_window, 2)}"
        f" steps of the {config.duration_s} s run",
    )
    truth_model, filter_model, sensor = build_models(config)
    phase(f"simulating {config.runs} true tracks and their RSSI")
    truth, commands, z = simulate_truth(config, truth_model, sensor)
    phase("computing the PCRLB")
    x0_hat = np.asarray(config.x0_hat, dtype=float)
    P0 = np.asarray(config.P0, dtype=float)

    # Both bounds use the known command: a valid lower bound for an estimator that knows the
    # command, hence also for one that does not. The estimator-model bound uses the filter's
    # sigma_w (§3.4), the true-model bound the truth's; one recursion when they agree.
    est_tr = gauss_markov_transition(filter_model, "known")
    true_tr = gauss_markov_transition(truth_model, "known")
    bound = pcrlb(est_tr.F, est_tr.Q, sensor, truth[:, 1:], P0, config.p_miss)
    true_bound = (
        bound
        if np.array_equal(true_tr.Q, est_tr.Q)
        else pcrlb(true_tr.F, true_tr.Q, sensor, truth[:, 1:], P0, config.p_miss)
    )
    bound_stds = {
        "estimator_model": bound.std("filtered"),
        "true_model": true_bound.std("filtered"),
    }

    transition = gauss_markov_transition(filter_model, config.command)
    known = gauss_markov_transition(filter_model, "known")
    chain = filter_model.command
    options = registry.EstimatorOptions(
        particles=config.particles,
        command=config.command,
        known_transition=known,
        command_levels=chain.levels,
        command_transition=chain.transition,
        command_initial=chain.initial,
    )
    u = commands if config.command == "known" else None
    outcomes: dict[str, EstimatorOutcome] = {}
    for i, name in enumerate(config.estimators, start=1):
        phase(
            f"estimator {name} ({i} of {len(config.estimators)}) on {config.runs} "
            f"realizations x {K} steps"
        )
        own = dataclasses.replace(
            options, extra=MappingProxyType(dict(config.estimator_params.get(name, {})))
        )
        est = registry.create(
            name, transition, sensor, rng=estimator_rng(config.seed, name), options=own
        )
        start = time.perf_counter()
        result = est.run(z, x0_hat, P0, u)
        elapsed = time.perf_counter() - start
        outcomes[name] = _evaluate(name, result, elapsed, truth, times_s, bound_stds, config, k0)

    summary: dict[str, Any] = {
        "parameters": config.model_dump(mode="json"),
        "runs": config.runs,
        "steps": K,
        "stations_m": station_coordinates(config).tolist(),
        "transient_s": config.transient_s,
        "truth_varies": bool(np.ptp(truth, axis=0).max() > 0.0),
        "sqrt_pcrlb_after_convergence": {
            name: bound_after_convergence(std, k0) for name, std in bound_stds.items()
        },
        "estimators": {name: o.summary for name, o in outcomes.items()},
    }
    if summary["truth_varies"] and config.runs >= 8:

        def bound_of(idx: np.ndarray) -> np.ndarray:
            sub = pcrlb(est_tr.F, est_tr.Q, sensor, truth[idx, 1:], P0, config.p_miss)
            return sub.std("filtered")

        summary["distance_breakdown"] = distance_breakdown(
            truth, sensor.stations_m, k0, outcomes, bound_of
        )
    return TrackingStudy(
        config=config,
        times_s=times_s,
        truth=truth,
        commands=commands,
        measurements=z,
        stations=sensor.stations_m.copy(),
        bound=bound,
        true_bound=true_bound,
        outcomes=outcomes,
        summary=summary,
    )


def save_tracking_data(study: TrackingStudy, path: str | Path) -> Path:
    """Write truth, measurements, stations, every filter output and the parameters (JSON
    string under ``parameters_json``) to an ``.npz`` file; filter arrays are named
    ``<estimator>.<field>`` (x_prior, P_prior, x_post, P_post, innovations, S)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = {  # np.ndarray values (Any: savez's **kwds typing)
        "times_s": study.times_s,
        "truth": study.truth,
        "commands": study.commands,
        "measurements": study.measurements,
        "stations_m": study.stations,
        "pcrlb_filtered": study.bound.filtered,
        "pcrlb_predicted": study.bound.predicted,
        "pcrlb_true_model_filtered": study.true_bound.filtered,
        "x0_hat": np.asarray(study.config.x0_hat, dtype=float),
        "P0": np.asarray(study.config.P0, dtype=float),
        "parameters_json": np.array(json.dumps(study.config.model_dump(mode="json"))),
    }
    for name, o in study.outcomes.items():
        for field in ("x_prior", "P_prior", "x_post", "P_post", "innovations", "S"):
            arrays[f"{name}.{field}"] = getattr(o.result, field)
    with p.open("wb") as fh:
        np.savez(fh, **arrays)
    return p


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value
