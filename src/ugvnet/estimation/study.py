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
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ugvnet.errors import require
from ugvnet.estimation import indices as ix
from ugvnet.estimation import registry
from ugvnet.estimation.base import Estimator, FilterResult, LinearTransition
from ugvnet.estimation.config import TrackingConfig
from ugvnet.estimation.models import gauss_markov_transition
from ugvnet.estimation.pcrlb import Pcrlb, information_sum, pcrlb, pcrlb_recursion
from ugvnet.estimation.streaming import (
    TWO_SIGMA_GROUPS,
    IndexAccumulator,
    Indices,
    position_error_after,
    speed_errors,
)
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

    result: the filter outputs (R, K, ...); in ``summary`` mode those of realization 0 only
    (R = 1). elapsed_s: wall time of the filter runs (cost only; not of the indices).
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
    (JSON-ready). store: the mode of :data:`STORE_MODES` that made it; in ``summary`` mode
    truth, commands and measurements hold realization 0 only (R = 1, the realization the
    single-track figures show) and :attr:`runs` is the number of realizations.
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
    store: str = "full"

    @property
    def runs(self) -> int:
        """Realizations of the study (every index is over all of them)."""
        return self.config.runs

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


def _true_initial_states(config: TrackingConfig) -> np.ndarray:
    """x(0) of every realization (R, 6): drawn from N(x0_hat, P0) (stream 0) when the
    truth's start is sampled, else x0_hat for all."""
    x0_hat = np.asarray(config.x0_hat, dtype=float)
    if config.truth_x0 != "sampled":
        return np.broadcast_to(x0_hat, (config.runs, 6)).copy()
    P0 = np.asarray(config.P0, dtype=float)
    return _rng(config.seed, 0).multivariate_normal(x0_hat, P0, size=config.runs, method="cholesky")


def simulate_truth(
    config: TrackingConfig, truth_model: GaussMarkovModel, sensor: RssiSensor
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True states (R, K+1, 6), commands (R, K, 2) and measurements (R, K, M)."""
    R, K = config.runs, config.steps
    x0 = _true_initial_states(config)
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


@dataclass(frozen=True)
class _Chunk:
    """Realizations ``rows`` of the study: truth (C, K+1, 6), commands (C, K, 2) and
    measurements (C, K, M) (None when not measured)."""

    rows: slice
    runs: int
    truth: np.ndarray
    commands: np.ndarray
    measurements: np.ndarray | None

    @property
    def done_text(self) -> str:
        return f"{self.rows.start + 1}-{self.rows.stop} of {self.runs}"


def _after_draws(
    seed: int, stream: int, runs: int, chunk: int, draw: Callable[[np.random.Generator, int], Any]
) -> np.random.Generator:
    """Stream ``stream``'s generator after ``draw(rng, c)`` for consecutive chunks of c
    realizations covering all ``runs``: the state one whole-batch draw leaves it in."""
    rng = _rng(seed, stream)
    for start in range(0, runs, chunk):
        draw(rng, min(chunk, runs - start))
    return rng


def simulate_chunks(
    config: TrackingConfig,
    truth_model: GaussMarkovModel,
    sensor: RssiSensor,
    chunk: int,
    measure: bool = True,
) -> Iterator[_Chunk]:
    """:func:`simulate_truth` ``chunk`` realizations at a time, with the same draws.

    Each whole-batch draw of :func:`simulate_truth` is one call that fills an (R, ...) array
    row after row, so consecutive calls for consecutive chunks on the same generator give
    the same numbers. Where one stream serves two draws in turn (the Markov command
    uniforms, then the process noise; the RSSI noise, then the misses), the second draw
    comes from a copy of the stream advanced past the first draw of every realization
    (:func:`_after_draws`: the first draw is made once more and thrown away). The states
    equal :func:`simulate_truth`'s up to the last bits of the batched matrix products.
    """
    R, K = config.runs, config.steps
    m = sensor.stations_m.shape[0]
    x0 = _true_initial_states(config)
    scripted = config.command_process == "scripted"
    schedule = (
        section51_schedule(
            tuple(config.turn_times_s), tuple(config.turn_levels), config.turn_duration_s
        )
        if scripted
        else None
    )
    chain = truth_model.command
    command_rng = _rng(config.seed, 1)
    motion_rng = (
        command_rng
        if scripted
        else _after_draws(config.seed, 1, R, chunk, lambda g, c: g.random((c, K)))
    )
    noise_rng = _rng(config.seed, 2)
    miss_rng = None
    if measure and sensor.p_miss > 0.0:
        miss_rng = _after_draws(config.seed, 2, R, chunk, lambda g, c: g.standard_normal((c, K, m)))
    for start in range(0, R, chunk):
        rows = slice(start, min(start + chunk, R))
        c = rows.stop - rows.start
        if scripted:
            traj = truth_model.simulate(motion_rng, c, K, x0[rows], schedule)
        else:
            levels = chain.levels[chain.sample_indices(command_rng, c, K)]
            traj = truth_model.simulate(motion_rng, c, K, x0[rows], levels)
        z = sensor.measure(noise_rng, traj.states[:, 1:], miss_rng) if measure else None
        yield _Chunk(rows, R, traj.states, traj.commands, z)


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


def _full_indices(
    result: FilterResult, truth: np.ndarray, config: TrackingConfig, k0: int
) -> Indices:
    """Every index from the stored outputs of all realizations (``store = "full"``)."""
    err_prior = truth[:, 1:] - result.x_prior
    err_post = truth[:, 1:] - result.x_post
    w = slice(k0, None)
    innov, S = result.innovations[:, w], result.S[:, w]
    e = ix.standardized_innovations(innov, S)
    conf, tol = config.confidence, config.max_outside_fraction
    whiteness = ix.whiteness_test(e, conf)
    family = family_confidence(conf, e.shape[-1])
    speed_err = speed_errors(truth, result.x_post)
    return Indices(
        zero_mean=ix.zero_mean_test(e, conf),
        whiteness=whiteness,
        wssr=ix.wssr_test(innov, S, config.wssr_window, conf),
        nees=ix.nees_test(err_post[:, w], result.P_post[:, w], conf, tol),
        nis=ix.nis_test(innov, S, conf, tol),
        zero_mean_family=ix.zero_mean_test(e, family).realization_passed,
        whiteness_family=ix.whiteness_test(
            e, family, whiteness.max_outside_fraction
        ).realization_passed,
        rmse_prior=ix.rmse(err_prior),
        rmse_post=ix.rmse(err_post),
        position_rmse=ix.combined_rmse(err_post, POS_IDX),
        velocity_rmse=ix.combined_rmse(err_post, VEL_IDX),
        acceleration_rmse=ix.combined_rmse(err_post, ACC_IDX),
        speed_rmse=np.sqrt(np.mean(speed_err**2, axis=0)),
        within_two_sigma_prior={
            key: _within_two_sigma(err_prior[:, w], result.P_prior[:, w], idx)
            for key, idx in TWO_SIGMA_GROUPS.items()
        },
    )


def _outcome(
    name: str,
    result: FilterResult,
    elapsed_s: float,
    found: Indices,
    times_s: np.ndarray,
    bound_stds: dict[str, np.ndarray],
    config: TrackingConfig,
    k0: int,
) -> EstimatorOutcome:
    """The estimator's outcome and summary from its indices (either store mode)."""
    zero_mean, whiteness, wssr = found.zero_mean, found.whiteness, found.wssr
    nees, nis = found.nees, found.nis
    rmse_post, pos, vel = found.rmse_post, found.position_rmse, found.velocity_rmse
    speed = found.speed_rmse
    t_conv = speed_convergence_time(
        times_s, speed, config.convergence_factor, config.convergence_dwell_s, config.period_s
    )
    R, K = config.runs, config.steps
    m = zero_mean.statistic.shape[0]
    summary: dict[str, Any] = {
        "zero_mean": [
            {
                "component": f"station {i + 1}",
                "statistic": float(zero_mean.statistic[i]),
                "bound": float(zero_mean.bound[i]),
                "passed": bool(zero_mean.passed[i]),
                "realization_pass_fraction": float(zero_mean.realization_pass_fraction[i]),
            }
            for i in range(m)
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
            for i in range(m)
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
            "acceleration_mps2": _after(found.acceleration_rmse, k0),
            "per_state": {n: _after(rmse_post[:, i], k0) for i, n in enumerate(STATE_NAMES)},
        },
        "within_two_sigma_prior": dict(found.within_two_sigma_prior),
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
    summary["realization_checks"] = realization_checks(
        found.zero_mean_family, found.whiteness_family, wssr, nees, nis
    )
    return EstimatorOutcome(
        name=name,
        result=result,
        elapsed_s=elapsed_s,
        zero_mean=zero_mean,
        whiteness=whiteness,
        wssr=wssr,
        nees=nees,
        nis=nis,
        rmse_prior=found.rmse_prior,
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


def family_confidence(confidence: float, measurements: int) -> float:
    """The per-station level 1 - (1 - confidence)/m that makes the m station tests of one
    realization a family-wise ``confidence`` test (Bonferroni)."""
    return 1.0 - (1.0 - confidence) / measurements


def realization_checks(
    zero_mean_family: np.ndarray,
    whiteness_family: np.ndarray,
    wssr: ix.WssrTest,
    nees: ix.ChiSquareBandTest,
    nis: ix.ChiSquareBandTest,
) -> dict[str, dict[str, Any]]:
    """Per test, how many realizations pass on their own, each judged at a family-wise
    confidence (95 %): the per-station zero-mean and whiteness verdicts (R, m) are taken at
    the Bonferroni level of :func:`family_confidence`, so a consistent filter passes a
    realization with probability >= confidence. Realizations are independent, so the count
    is binomial. The WSSR, NEES and NIS per-realization verdicts come with their tests.
    """
    passed = {
        "zero_mean": zero_mean_family.all(axis=1),
        "whiteness": whiteness_family.all(axis=1),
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


def nearest_station_medians(truth: np.ndarray, stations: np.ndarray, k0: int) -> np.ndarray:
    """Per realization, the median over the steps after the transient of the distance from
    the true position to the nearest station: truth (R, K+1, 6), stations (M, 2) -> (R,) m."""
    pos = truth[:, 1 + k0 :][..., [POS_IDX[0], POS_IDX[1]]]  # (R, K', 2)
    dist = np.linalg.norm(pos[:, :, None, :] - stations[None, None], axis=-1).min(axis=-1)
    return np.median(dist, axis=1)


def distance_groups(medians: np.ndarray, bins: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Quantile edges (bins + 1,) of the medians (R,) and each realization's group (R,)."""
    edges = np.quantile(medians, np.linspace(0.0, 1.0, bins + 1))
    group = np.clip(np.searchsorted(edges, medians, side="right") - 1, 0, bins - 1)
    return edges, group


def distance_breakdown(
    edges: np.ndarray,
    group: np.ndarray,
    k0: int,
    names: list[str],
    bound_of: Callable[[int], np.ndarray],
    rmse_of: Callable[[str, np.ndarray], float],
) -> list[dict[str, Any]]:
    """Position RMSE against sqrt(PCRLB) for realizations grouped by how close their track
    passes to the stations (:func:`distance_groups` of :func:`nearest_station_medians`).
    ``bound_of(b)`` returns the estimator-model bound std (K, 6) of group ``b``'s
    realizations (the PCRLB is an average over trajectories, so each group gets its own);
    ``rmse_of(name, indices)`` estimator ``name``'s position RMSE after the transient over
    those realizations (m).
    """
    rows = []
    for b in range(edges.size - 1):
        idx = np.flatnonzero(group == b)
        if idx.size == 0:
            continue
        bound = bound_after_convergence(bound_of(b), k0)
        rows.append(
            {
                "median_distance_m": [float(edges[b]), float(edges[b + 1])],
                "runs": int(idx.size),
                "sqrt_pcrlb_position_m": bound["position_m"],
                "rmse_position_m": {name: rmse_of(name, idx) for name in names},
            }
        )
    return rows


#: How the study keeps the filter outputs: ``full`` stores every output of every
#: realization (``--save-data`` and the per-realization arrays of :class:`TrackingStudy`);
#: ``summary`` filters chunks of realizations and keeps only the sums the indices need
#: (:mod:`ugvnet.estimation.streaming`). Both give the same summary.
STORE_MODES = ("full", "summary")
#: Realizations filtered at once in ``summary`` mode (any size gives the same results).
DEFAULT_CHUNK = 250
#: Realizations below which the distance breakdown is not reported (4 groups of 2).
DISTANCE_MIN_RUNS = 8


def run_tracking_study(
    config: TrackingConfig,
    on_phase: Callable[[str], None] | None = None,
    store: str = "full",
    chunk: int = DEFAULT_CHUNK,
) -> TrackingStudy:
    """Run the study of ``config``: truth, measurements, every estimator, every index.

    ``on_phase`` (optional) is told each phase as it starts (for progress displays).
    ``store`` is one of :data:`STORE_MODES`; in ``summary`` mode ``chunk`` realizations
    are simulated and filtered at a time (peak memory grows with ``chunk``, not with
    ``config.runs``), and only estimators whose registry factory declares
    ``batch_invariant`` (:func:`ugvnet.estimation.registry.batch_invariant`) are allowed:
    a particle filter's draws depend on how many realizations share its generator."""
    require(store in STORE_MODES, "store", store, " or ".join(STORE_MODES))
    require(
        isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1,
        "chunk",
        chunk,
        "an integer >= 1 (realizations)",
    )
    if store == "summary":
        refused = [n for n in config.estimators if not registry.batch_invariant(n)]
        require(
            not refused,
            "store",
            store,
            "full for estimators "
            + ", ".join(refused)
            + " (their random draws depend on the batch; summary mode supports "
            + ", ".join(n for n in registry.available() if registry.batch_invariant(n))
            + ")",
        )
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
    if store == "summary":
        return _run_summary(config, phase, chunk, times_s, k0)
    return _run_full(config, phase, times_s, k0)


def _estimators(
    config: TrackingConfig, filter_model: GaussMarkovModel, sensor: RssiSensor
) -> dict[str, Estimator]:
    """{name: estimator} of the configuration, each with its own seeded generator."""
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
    out: dict[str, Estimator] = {}
    for name in config.estimators:
        own = dataclasses.replace(
            options, extra=MappingProxyType(dict(config.estimator_params.get(name, {})))
        )
        out[name] = registry.create(
            name, transition, sensor, rng=estimator_rng(config.seed, name), options=own
        )
    return out


def _bound_models(
    truth_model: GaussMarkovModel, filter_model: GaussMarkovModel
) -> tuple[LinearTransition, LinearTransition, bool]:
    """(estimator-model transition, true-model transition, whether the two bounds agree).

    Both bounds use the known command: a valid lower bound for an estimator that knows the
    command, hence also for one that does not. The estimator-model bound uses the filter's
    sigma_w (§3.4), the true-model bound the truth's; one recursion when they agree."""
    est_tr = gauss_markov_transition(filter_model, "known")
    true_tr = gauss_markov_transition(truth_model, "known")
    return est_tr, true_tr, bool(np.array_equal(true_tr.Q, est_tr.Q))


def _study_summary(
    config: TrackingConfig,
    k0: int,
    truth_varies: bool,
    bound_stds: dict[str, np.ndarray],
    outcomes: dict[str, EstimatorOutcome],
) -> dict[str, Any]:
    return {
        "parameters": config.model_dump(mode="json"),
        "runs": config.runs,
        "steps": config.steps,
        "stations_m": station_coordinates(config).tolist(),
        "transient_s": config.transient_s,
        "truth_varies": truth_varies,
        "sqrt_pcrlb_after_convergence": {
            name: bound_after_convergence(std, k0) for name, std in bound_stds.items()
        },
        "estimators": {name: o.summary for name, o in outcomes.items()},
    }


def _estimator_phase(name: str, i: int, config: TrackingConfig, what: str = "") -> str:
    return (
        f"estimator {name} ({i} of {len(config.estimators)}) on {config.runs} "
        f"realizations x {config.steps} steps{what}"
    )


def _run_full(
    config: TrackingConfig, phase: Callable[[str], None], times_s: np.ndarray, k0: int
) -> TrackingStudy:
    """``store = "full"``: every array of every realization, then the indices."""
    truth_model, filter_model, sensor = build_models(config)
    phase(f"simulating {config.runs} true tracks and their RSSI")
    truth, commands, z = simulate_truth(config, truth_model, sensor)
    phase("computing the PCRLB")
    x0_hat = np.asarray(config.x0_hat, dtype=float)
    P0 = np.asarray(config.P0, dtype=float)
    est_tr, true_tr, same = _bound_models(truth_model, filter_model)
    bound = pcrlb(est_tr.F, est_tr.Q, sensor, truth[:, 1:], P0, config.p_miss)
    true_bound = (
        bound if same else pcrlb(true_tr.F, true_tr.Q, sensor, truth[:, 1:], P0, config.p_miss)
    )
    bound_stds = {
        "estimator_model": bound.std("filtered"),
        "true_model": true_bound.std("filtered"),
    }
    u = commands if config.command == "known" else None
    outcomes: dict[str, EstimatorOutcome] = {}
    for i, (name, est) in enumerate(_estimators(config, filter_model, sensor).items(), start=1):
        phase(_estimator_phase(name, i, config))
        start = time.perf_counter()
        result = est.run(z, x0_hat, P0, u)
        elapsed = time.perf_counter() - start
        found = _full_indices(result, truth, config, k0)
        outcomes[name] = _outcome(name, result, elapsed, found, times_s, bound_stds, config, k0)

    truth_varies = bool(np.ptp(truth, axis=0).max() > 0.0)
    summary = _study_summary(config, k0, truth_varies, bound_stds, outcomes)
    if truth_varies and config.runs >= DISTANCE_MIN_RUNS:
        edges, group = distance_groups(nearest_station_medians(truth, sensor.stations_m, k0))

        def bound_of(b: int) -> np.ndarray:
            idx = np.flatnonzero(group == b)
            sub = pcrlb(est_tr.F, est_tr.Q, sensor, truth[idx, 1:], P0, config.p_miss)
            return sub.std("filtered")

        def rmse_of(name: str, idx: np.ndarray) -> float:
            err = truth[idx, 1:] - outcomes[name].result.x_post[idx]
            return _after(ix.combined_rmse(err, POS_IDX), k0)

        summary["distance_breakdown"] = distance_breakdown(
            edges, group, k0, list(outcomes), bound_of, rmse_of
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


def _truth_may_vary(config: TrackingConfig) -> bool:
    """False only when every realization's truth is certainly the same track (no random
    initial state, no process noise, scripted commands): then the distance breakdown,
    which needs varying tracks, needs no first pass over the truth."""
    truth_sw = config.sigma_w if config.truth_sigma_w is None else config.truth_sigma_w
    return config.truth_x0 == "sampled" or truth_sw > 0.0 or config.command_process != "scripted"


def _run_summary(
    config: TrackingConfig,
    phase: Callable[[str], None],
    chunk: int,
    times_s: np.ndarray,
    k0: int,
) -> TrackingStudy:
    """``store = "summary"``: simulate and filter ``chunk`` realizations at a time and
    accumulate the indices (:mod:`ugvnet.estimation.streaming`) and the PCRLB information
    (:func:`~ugvnet.estimation.pcrlb.information_sum`, additive over realizations). The
    distance breakdown groups realizations by quantiles over all of them, so when the truth
    may vary a first pass simulates the true tracks alone to find each realization's group.
    Realization 0 (the one the single-track figures show) is kept whole."""
    R, K = config.runs, config.steps
    truth_model, filter_model, sensor = build_models(config)
    m = sensor.stations_m.shape[0]
    x0_hat = np.asarray(config.x0_hat, dtype=float)
    P0 = np.asarray(config.P0, dtype=float)
    estimators = _estimators(config, filter_model, sensor)
    group: np.ndarray | None = None
    edges = np.empty(0)
    if R >= DISTANCE_MIN_RUNS and _truth_may_vary(config):
        medians = np.empty(R)
        for part in simulate_chunks(config, truth_model, sensor, chunk, measure=False):
            phase(f"grouping the true tracks by distance: realizations {part.done_text}")
            medians[part.rows] = nearest_station_medians(part.truth, sensor.stations_m, k0)
        edges, group = distance_groups(medians)
    bins = edges.size - 1 if group is not None else 1
    info = np.zeros((bins, K, 6, 6))  # PCRLB information sums, per distance group
    lo = hi = None  # running min and max of the truth over realizations
    position_sq = {name: np.empty(R) for name in estimators}
    family = family_confidence(config.confidence, m)
    acc = {
        name: IndexAccumulator(
            R,
            K,
            m,
            k0,
            config.wssr_window,
            config.confidence,
            family,
            config.max_outside_fraction,
        )
        for name in estimators
    }
    elapsed = dict.fromkeys(estimators, 0.0)
    kept: dict[str, FilterResult] = {}
    first: tuple[np.ndarray, ...] = ()
    phase(f"simulating realizations 1-{min(chunk, R)} of {R} and their RSSI")
    for part in simulate_chunks(config, truth_model, sensor, chunk):
        assert part.measurements is not None  # measured chunks
        if not first:
            first = tuple(a[:1].copy() for a in (part.truth, part.commands, part.measurements))
        lo = part.truth.min(axis=0) if lo is None else np.minimum(lo, part.truth.min(axis=0))
        hi = part.truth.max(axis=0) if hi is None else np.maximum(hi, part.truth.max(axis=0))
        phase(f"PCRLB information of realizations {part.done_text}")
        if group is None:
            info[0] += information_sum(sensor, part.truth[:, 1:], config.p_miss)
        else:
            local = group[part.rows]
            for b in range(bins):
                rows = np.flatnonzero(local == b)
                if rows.size:
                    info[b] += information_sum(sensor, part.truth[rows, 1:], config.p_miss)
        u = part.commands if config.command == "known" else None
        for i, (name, est) in enumerate(estimators.items(), start=1):
            phase(_estimator_phase(name, i, config, f": realizations {part.done_text}"))
            start = time.perf_counter()
            result = est.run(part.measurements, x0_hat, P0, u)
            elapsed[name] += time.perf_counter() - start
            acc[name].add(part.truth, result)
            position_sq[name][part.rows] = position_error_after(part.truth, result.x_post, k0)
            if part.rows.start == 0:
                kept[name] = _first_realization(result)
            del result  # only the sums outlive the chunk
        if part.rows.stop < R:
            following = f"{part.rows.stop + 1}-{min(part.rows.stop + chunk, R)} of {R}"
            phase(f"simulating realizations {following} and their RSSI")
        del part, u
    assert first and lo is not None and hi is not None  # R >= 1
    phase("computing the PCRLB and the indices")
    est_tr, true_tr, same = _bound_models(truth_model, filter_model)
    expected = info.sum(axis=0) / R
    bound = pcrlb_recursion(est_tr.F, est_tr.Q, expected, P0)
    true_bound = bound if same else pcrlb_recursion(true_tr.F, true_tr.Q, expected, P0)
    bound_stds = {
        "estimator_model": bound.std("filtered"),
        "true_model": true_bound.std("filtered"),
    }
    outcomes = {
        name: _outcome(
            name, kept[name], elapsed[name], acc[name].result(), times_s, bound_stds, config, k0
        )
        for name in estimators
    }
    truth_varies = bool((hi - lo).max() > 0.0)
    summary = _study_summary(config, k0, truth_varies, bound_stds, outcomes)
    if truth_varies and group is not None:
        steps_after = K - k0

        def bound_of(b: int) -> np.ndarray:
            size = int(np.sum(group == b))
            return pcrlb_recursion(est_tr.F, est_tr.Q, info[b] / size, P0).std("filtered")

        def rmse_of(name: str, idx: np.ndarray) -> float:
            return float(np.sqrt(np.sum(position_sq[name][idx]) / (idx.size * steps_after)))

        summary["distance_breakdown"] = distance_breakdown(
            edges, group, k0, list(outcomes), bound_of, rmse_of
        )
    return TrackingStudy(
        config=config,
        times_s=times_s,
        truth=first[0],
        commands=first[1],
        measurements=first[2],
        stations=sensor.stations_m.copy(),
        bound=bound,
        true_bound=true_bound,
        outcomes=outcomes,
        summary=summary,
        store="summary",
    )


def _first_realization(result: FilterResult) -> FilterResult:
    """Realization 0 of a chunk's result, as an R = 1 result that owns its arrays."""

    def one(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[:1])

    return FilterResult(
        x_prior=one(result.x_prior),
        P_prior=one(result.P_prior),
        x_post=one(result.x_post),
        P_post=one(result.P_post),
        innovations=one(result.innovations),
        S=one(result.S),
        x0=one(result.x0),
        P0=np.asarray(result.P0).copy(),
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
