r"""On-board localization for every node: one batched EKF over all N nodes (issue 4, item 4).

Every node measures RSSI (Eq. 5) from M base stations laid across the area and runs the EKF
of the tracking issue (Eq. 1-6) on it. The N filters are independent, so they are one
batched filter with the nodes as the batch: one ``step`` per filter period T updates all N
estimates with stacked matrix products, never a Python loop over nodes.

Each step the simulator hands every router a
:class:`~ugvnet.routing.base.LocationEstimate` with the node's own posterior mean and
covariance; protocols that use positions (``locpred-let``) put them on their Hellos.

Truth. Measurements are taken from the true positions the mobility model gives at the
step time; the filter's motion model is the Gauss-Markov model of Eq. 3 with the command
treated as unknown (:func:`~ugvnet.estimation.models.gauss_markov_transition`). Under
Random Waypoint that model is mismatched on purpose: a node does not know how it will move.

Initialisation. x(0|0) is drawn from N(x_true(0), P(0|0)) with P(0|0) diagonal
(``init_sigma_pos_m``, ``init_sigma_vel_mps``, ``init_sigma_acc_mps2``), so that the filter's
initial covariance is honest about its initial error.

``exact = true`` switches every noise source off (shadowing, initial error) and feeds the
filter the true state each step (its covariance becomes zero): routers then see exact
positions and velocities, which is how the closed-form link-lifetime test is run.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from ugvnet.config_io import StrictModel, build_model
from ugvnet.estimation import registry as estimators
from ugvnet.estimation.ekf import GaussianState
from ugvnet.estimation.models import gauss_markov_transition
from ugvnet.mobility.gauss_markov import GaussMarkovModel
from ugvnet.netsim.services import NodeService, ServiceContext
from ugvnet.routing.base import Event, LocationEstimate, Router
from ugvnet.sensing.layouts import custom_layout, grid_layout
from ugvnet.sensing.rssi import RssiSensor

#: Name under which the service is registered with the simulator.
SERVICE_NAME = "localization"


class LocalizationParams(StrictModel):
    """Parameters of the localization service (defaults: the paper's §5.1 EKF).

    Base stations: ``layout = "grid"`` puts one at the centre of every cell of a grid of
    cells at most ``spacing_m`` on a side over the simulation area
    (:func:`ugvnet.sensing.layouts.grid_layout`; 500 m over 2000 m x 1500 m: 4 x 3 = 12
    stations); ``layout = "custom"`` uses the ``stations_m`` coordinates. ``period_s`` is the
    filter period T.

    Process noise: ``sigma_w_mps2`` defaults to 5 m/s^2, not the paper's 0.5 (§5.1 tracks a
    smooth Gauss-Markov path; network nodes under Random Waypoint turn abruptly at 45 m/s,
    and with 0.5 the filter loses them: position RMSE 229 m against 67 m with 5, measured on
    100 RWP nodes, docs/locpred.md).
    """

    period_s: float = Field(0.5, ge=1e-2, le=3600.0)
    layout: Literal["grid", "custom"] = "grid"
    spacing_m: float = Field(500.0, ge=1.0, le=1e6)
    stations_m: (
        list[
            tuple[
                Annotated[float, Field(ge=-1e7, le=1e7)], Annotated[float, Field(ge=-1e7, le=1e7)]
            ]
        ]
        | None
    ) = None
    z0_db: float = Field(90.0, ge=-300.0, le=300.0)
    eta: float = Field(3.0, ge=1.0, le=10.0)
    sigma_v_db: float = Field(4.0, ge=0, le=100.0)
    p_miss: float = Field(0.0, ge=0, lt=1)
    alpha: float = Field(0.6, ge=0, le=1)
    sigma_w_mps2: float = Field(5.0, ge=0, le=1e3)
    init_sigma_pos_m: float = Field(20.0, ge=0, le=1e7)
    init_sigma_vel_mps: float = Field(10.0, ge=0, le=1e4)
    init_sigma_acc_mps2: float = Field(1.0, ge=0, le=1e4)
    exact: bool = False
    #: Any registered estimator (``ugvnet.estimation.registry``: ekf, ukf, pf, imm, ...);
    #: the command is unknown to it, multiple-model filters use the default command chain.
    estimator: str = "ekf"
    particles: int = Field(1000, ge=10, le=1_000_000)  # > 6 for an invertible 6-D covariance
    #: The estimator's own settings (``ugvnet.estimation.registry.settings``), e.g.
    #: ``{resample_threshold = 0.3}`` for ``pf``; checked when the service is built.
    estimator_params: dict[str, Any] = Field(default_factory=dict)


def true_states(positions_m: np.ndarray, velocities_mps: np.ndarray) -> np.ndarray:
    """6-state vectors [x, vx, ax, y, vy, ay] from (N, 2) positions and velocities, (N, 6).

    Accelerations are set to zero (the simulator's mobility interface has none)."""
    n = positions_m.shape[0]
    out = np.zeros((n, 6))
    out[:, 0], out[:, 3] = positions_m[:, 0], positions_m[:, 1]
    out[:, 1], out[:, 4] = velocities_mps[:, 0], velocities_mps[:, 1]
    return out


def station_layout(params: LocalizationParams, width_m: float, height_m: float) -> np.ndarray:
    """The base-station coordinates (M, 2) in metres of ``params`` over the area."""
    if params.layout == "custom":
        return custom_layout(params.stations_m or [], "services.localization.stations_m")
    return grid_layout((0.0, width_m, 0.0, height_m), params.spacing_m)


class BatchedLocalizer:
    """One filter (the EKF by default, or any registered estimator) over all N nodes (the
    batch), stepped every ``params.period_s``.

    Parameters
    ----------
    params: the service parameters. n_nodes: N. width_m, height_m: the area.
    rng: the only source of randomness (initial errors, RSSI shadowing, missed readings).
    """

    def __init__(
        self,
        params: LocalizationParams,
        n_nodes: int,
        width_m: float,
        height_m: float,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.n_nodes = n_nodes
        self.rng = rng
        stations = station_layout(params, width_m, height_m)
        self.sensor = RssiSensor.create(
            stations,
            z0_db=params.z0_db,
            eta=params.eta,
            sigma_v_db=0.0 if params.exact else params.sigma_v_db,
            p_miss=0.0 if params.exact else params.p_miss,
        )
        motion = GaussMarkovModel(
            T=params.period_s, alpha=params.alpha, sigma_w=params.sigma_w_mps2, vmax=None
        )
        options = estimators.EstimatorOptions(
            particles=params.particles,
            command="unknown",
            known_transition=gauss_markov_transition(motion, "known"),
            command_levels=motion.command.levels,
            command_transition=motion.command.transition,
            command_initial=motion.command.initial,
            extra=MappingProxyType(dict(params.estimator_params)),
        )
        # The filter draws from its own child stream, so switching estimators leaves the
        # measurements and initial errors (drawn from ``rng``) unchanged.
        self.filter = estimators.create(
            params.estimator,
            gauss_markov_transition(motion, "unknown"),
            self.sensor,
            rng=rng.spawn(1)[0],
            options=options,
        )
        self._filter_state: object = None
        sd = np.array(
            [params.init_sigma_pos_m, params.init_sigma_vel_mps, params.init_sigma_acc_mps2] * 2
        )
        self.P0 = np.diag(sd**2)
        self.state: GaussianState | None = None

    def start(self, truth: np.ndarray) -> GaussianState:
        """x(0|0) for every node from the true states ``truth`` (N, 6)."""
        if self.params.exact:
            self.state = GaussianState(x=truth.copy(), P=np.zeros((self.n_nodes, 6, 6)))
        else:
            L = np.sqrt(np.diag(self.P0))
            x0 = truth + self.rng.standard_normal(truth.shape) * L
            self._filter_state = self.filter.initial_state(x0, self.P0, self.n_nodes)
            self.state = GaussianState(
                x=x0, P=np.broadcast_to(self.P0, (self.n_nodes, 6, 6)).copy()
            )
        return self.state

    def step(self, truth: np.ndarray) -> GaussianState:
        """Measure RSSI at the true states ``truth`` (N, 6) and advance all N filters by T."""
        if self.state is None:
            return self.start(truth)
        if self.params.exact:
            self.state = GaussianState(x=truth.copy(), P=np.zeros((self.n_nodes, 6, 6)))
            return self.state
        z = self.sensor.measure(self.rng, truth)
        self._filter_state, out = self.filter.step(self._filter_state, z)
        self.state = GaussianState(x=out.x_post, P=out.P_post)
        return self.state


def estimate_events(state: GaussianState) -> list[LocationEstimate]:
    """One :class:`LocationEstimate` per node from a batched state (N events).

    Every filter step makes N x 7 tuples of floats: ``struct.iter_unpack`` reads them
    straight from the arrays' bytes (the same float64 values as ``tolist()``, without its
    intermediate lists; a per-node comprehension spent 1.6x as long as ``tolist()`` and
    ``map``, which spent 1.3x as long as this, ``timeit`` on a 100-node state)."""
    n, dim = state.x.shape
    row = struct.Struct(f"={dim}d")  # one row: dim native float64s
    rows = row.iter_unpack(np.asarray(state.P, dtype=float).tobytes())  # C order: row by row
    covariances = zip(*[rows] * dim, strict=True)  # one iterator dim times: dim rows a node
    means = row.iter_unpack(np.asarray(state.x, dtype=float).tobytes())
    return list(map(LocationEstimate, means, covariances))


#: (positions(t), velocities(t)) of all nodes: what the service needs from the simulator.
TruthFn = Callable[[float], tuple[np.ndarray, np.ndarray]]


# ----------------------------------------------------------------------------- the service
class LocalizationService(NodeService):
    """The simulator service (:mod:`ugvnet.netsim.services`): every ``period_s`` it steps
    the batched EKF on RSSI taken at the true positions and hands each node's router its
    :class:`LocationEstimate`.

    At the end of the run :meth:`metrics` reports the localization error and, for routers
    that record predicted link lifetimes (``locpred-let``), the error of each prediction
    against the link's actual residual lifetime (see :func:`lifetime_errors`).
    """

    name = SERVICE_NAME

    def __init__(self, params: LocalizationParams, context: ServiceContext) -> None:
        self.params = params
        self.period_s = params.period_s
        self.start_s = 0.0
        self.duration_s = context.duration_s
        self.localizer = BatchedLocalizer(
            params, context.n_nodes, context.width_m, context.height_m, context.rng
        )
        self._times: list[float] = []
        self._positions: list[np.ndarray] = []
        self._sq_pos_err = 0.0
        self._sq_vel_err = 0.0
        self._samples = 0

    def step(
        self, now_s: float, positions_m: np.ndarray, velocities_mps: np.ndarray
    ) -> list[tuple[int, Event]]:
        truth = true_states(positions_m, velocities_mps)
        state = self.localizer.step(truth)
        self._times.append(now_s)
        self._positions.append(np.array(positions_m, dtype=float))
        err = state.x - truth
        self._sq_pos_err += float(np.sum(err[:, 0] ** 2 + err[:, 3] ** 2))
        self._sq_vel_err += float(np.sum(err[:, 1] ** 2 + err[:, 4] ** 2))
        self._samples += truth.shape[0]
        return list(enumerate(estimate_events(state)))

    def metrics(self, routers: Sequence[Router]) -> dict[str, Any]:
        n = max(self._samples, 1)
        out: dict[str, Any] = {
            "steps": len(self._times),
            "stations": int(self.localizer.sensor.dim),
            "position_rmse_m": float(np.sqrt(self._sq_pos_err / n)),
            "velocity_rmse_mps": float(np.sqrt(self._sq_vel_err / n)),
        }
        # the predictions of every router, in router order, as four columns: one zip per
        # router instead of a 4-tuple per prediction and NumPy parsing a list of them
        made_s: list[float] = []
        by: list[int] = []
        about: list[int] = []
        predicted: list[float] = []
        for r in routers:
            recorded = getattr(r, "predictions", ())
            if recorded:
                t, v, life = zip(*recorded, strict=True)
                made_s += t
                by += [r.address] * len(recorded)
                about += v
                predicted += life
        if made_s and self._times:
            params = getattr(routers[0], "params", None)
            range_m = float(getattr(params, "range_m", 250.0))
            cap_s = float(getattr(params, "lifetime_cap_s", np.inf))
            err, censored = lifetime_errors(
                np.asarray(self._times),
                np.stack(self._positions),
                np.array(made_s, dtype=float),
                np.array(by, dtype=np.int64),
                np.array(about, dtype=np.int64),
                np.array(predicted, dtype=float),
                range_m,
                cap_s,
            )
            out["link_lifetime_error_s"] = _summary(err)
            out["link_lifetime_error_s"]["censored"] = int(censored)
        return out


def lifetime_errors(
    times_s: np.ndarray,
    positions_m: np.ndarray,
    pred_t_s: np.ndarray,
    node_a: np.ndarray,
    node_b: np.ndarray,
    predicted_s: np.ndarray,
    range_m: float,
    cap_s: float = np.inf,
    chunk: int = 256,
) -> tuple[np.ndarray, int]:
    """Predicted minus actual residual link lifetime (s) for every prediction.

    ``times_s`` (K,) and ``positions_m`` (K, N, 2) are the true positions at the service's
    steps; prediction i was made at ``pred_t_s[i]`` by node ``node_a[i]`` about its link to
    ``node_b[i]``. The actual lifetime is the first time after ``pred_t_s`` at which the true
    distance exceeds ``range_m``, linearly interpolated between steps. Both values are
    clipped to ``cap_s``. A prediction whose link neither broke before the last step nor
    lasted ``cap_s`` is censored (no actual value): it is left out and counted.

    Returns (errors (M,), number censored), in prediction order.

    A run makes many predictions about few links (a 100-node ``locpred-let`` run: about
    70 000 predictions, one per Hello heard, on a few thousand links), so the distance
    series (K,) and the "next step out of range at or after step k" table (K + 1,) are
    computed once per distinct link, ``chunk`` links at a time, and each prediction only
    looks its answer up: O(K x links + predictions) instead of O(K x predictions). Blocks
    of 256 links keep each (K, chunk) array small enough to be reused from the allocator
    instead of fresh pages (2048: 37 ms, 256: 24 ms for 8 189 links and K = 201,
    ``timeit``-style best of 5 on a saved 100-node run's predictions).
    """
    K = times_s.shape[0]
    n = positions_m.shape[1] if positions_m.ndim == 3 else 0
    if pred_t_s.shape[0] == 0:
        return np.zeros(0), 0
    links, link_of = np.unique(
        node_a.astype(np.int64) * n + node_b.astype(np.int64), return_inverse=True
    )
    link_of = link_of.reshape(-1)
    d_out = np.empty(pred_t_s.shape[0])  # distance at the first step out of range
    d_before = np.empty(pred_t_s.shape[0])  # ... and at the step before it
    k_out = np.zeros(pred_t_s.shape[0], dtype=np.int64)  # 0 where the link never broke
    broke = np.zeros(pred_t_s.shape[0], dtype=bool)
    k_start = np.searchsorted(times_s, pred_t_s, side="left")  # first step at or after t0
    order = np.argsort(link_of, kind="stable")
    bounds = np.searchsorted(link_of[order], np.arange(0, links.shape[0] + chunk, chunk))
    steps = np.arange(K)[:, None]
    # x and y series apart, (K, N) each: gathering (K, L) columns of them and taking
    # sqrt(dx * dx + dy * dy) gives exactly ``np.linalg.norm(..., axis=-1)`` of the (K, L, 2)
    # differences (which squares, adds the two terms and takes the root), at a fraction of
    # the cost (norm's reduction over an axis of length 2 was most of this function)
    xs = np.ascontiguousarray(positions_m[..., 0])
    ys = np.ascontiguousarray(positions_m[..., 1])
    for c, lo in enumerate(range(0, links.shape[0], chunk)):
        ids = links[lo : lo + chunk]
        a, b = ids // n, ids % n
        dx = xs[:, a] - xs[:, b]
        dy = ys[:, a] - ys[:, b]
        d = np.sqrt(dx * dx + dy * dy)  # (K, L) distances
        # next_out[k, l]: the first step >= k at which link l is out of range (K: none)
        next_out = np.full((K + 1, ids.shape[0]), K, dtype=np.int64)
        next_out[:K] = np.where(d > range_m, steps, K)
        next_out = np.minimum.accumulate(next_out[::-1], axis=0)[::-1]
        sel = order[bounds[c] : bounds[c + 1]]  # the predictions about these links
        col = link_of[sel] - lo
        first = next_out[k_start[sel], col]
        hit = first < K
        k = np.where(hit, first, 0)
        broke[sel], k_out[sel] = hit, k
        d_out[sel] = d[k, col]
        d_before[sel] = d[np.maximum(k - 1, 0), col]
    k_prev = np.maximum(k_out - 1, 0)
    tp, tk = times_s[k_prev], times_s[k_out]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(d_out > d_before, (range_m - d_before) / (d_out - d_before), 0.0)
    crossing = np.where(k_out > k_start, tp + np.clip(frac, 0.0, 1.0) * (tk - tp), tk)
    actual = np.where(broke, np.maximum(crossing - pred_t_s, 0.0), np.inf)
    lasted_cap = ~broke & (times_s[-1] - pred_t_s >= cap_s)
    known = broke | lasted_cap
    pred = np.minimum(predicted_s, cap_s)
    return (pred - np.minimum(actual, cap_s))[known], int(np.sum(~known))


def _summary(x: np.ndarray) -> dict[str, Any]:
    if x.size == 0:
        return {"count": 0}
    q10, q50, q90 = np.percentile(x, [10, 50, 90])
    return {
        "count": int(x.size),
        "mean": float(np.mean(x)),
        "std": float(np.std(x)),
        "mean_abs": float(np.mean(np.abs(x))),
        "p10": float(q10),
        "median": float(q50),
        "p90": float(q90),
    }


def make_service(params: dict[str, Any], context: ServiceContext) -> LocalizationService:
    """The ``localization`` service's registry factory (entry point ``ugvnet.services``)."""
    return LocalizationService(
        build_model(LocalizationParams, dict(params), prefix="services.localization"), context
    )


make_service.params_schema = LocalizationParams  # type: ignore[attr-defined]
