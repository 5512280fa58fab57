"""Configuration of the §5.1 tracking study (`ugvnet track`), validated once at the edge.

Every parameter of the study is a field of :class:`TrackingConfig`; a TOML file given with
``--config`` holds any subset of them at top level (unknown keys are rejected). Defaults are
the paper's §5.1 values where the paper gives one (T, alpha, eta, z0, sigma_w, sigma_v, Vmax,
p_ij, Eq. 9, Eq. 10, 100 realizations) and documented choices elsewhere (docs/tracking.md).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, cast

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ugvnet.config_io import StrictModel, build_model, read_toml
from ugvnet.errors import InputError
from ugvnet.mobility.gauss_markov import DEFAULT_LEVELS, SECTION51_X0

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
#: Coordinates, speeds and other magnitudes beyond this are refused (1e7 m is 10 000 km).
MAX_MAGNITUDE = 1e7
Finite = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Probability = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Point = tuple[Finite, Finite]
#: Fewest particles a particle filter may use: its covariance of the 6-D state needs more
#: than 6 distinct particles to be invertible (the NEES needs its inverse).
MIN_PARTICLES = 10

#: x(0|0) of Eq. 9: [x, vx, ax, y, vy, ay] in m, m/s, m/s^2.
EQ9_X0 = cast(
    "tuple[float, float, float, float, float, float]", tuple(float(v) for v in SECTION51_X0)
)
#: P(0|0) of Eq. 10: diag(400^2, 15^2, 5^2, 400^2, 15^2, 5^2).
EQ10_P0 = tuple(
    tuple(float(v) for v in row) for row in np.diag([400.0, 15.0, 5.0, 400.0, 15.0, 5.0]) ** 2
)

#: Named station layouts: "default" (7 stations) or "default-N" (N = 3..7) from
#: :func:`ugvnet.sensing.layouts.default_tracking_layout`.
LAYOUT_NAMES = ("default", *(f"default-{n}" for n in range(3, 8)))


class TrackingConfig(StrictModel):
    """All parameters of the tracking study (units in the names; see docs/tracking.md)."""

    # --- motion model (Eq. 1-3) and the command chain
    period_s: Annotated[float, Field(ge=1e-3, le=60.0)] = 0.5
    alpha: Probability = 0.6
    sigma_w: Annotated[float, Field(ge=0, le=1e3)] = 0.5
    #: Process-noise std of the *true* motion; None: the filter's sigma_w (consistent model).
    #: The paper's §5.1 says "process noise is assumed to be zero": set 0 to follow it.
    truth_sigma_w: Annotated[float, Field(ge=0, le=1e3)] | None = None
    vmax_mps: Annotated[float, Field(gt=0, le=1e3)] | None = 45.0
    #: Optional (xmin, xmax, ymin, ymax) in metres; the true node reflects at its walls.
    area_m: tuple[Finite, Finite, Finite, Finite] | None = None
    command: Literal["known", "unknown"] = "known"
    command_process: Literal["scripted", "random"] = "scripted"
    command_levels: Annotated[list[Point], Field(min_length=1)] = [
        (float(v[0]), float(v[1])) for v in DEFAULT_LEVELS
    ]
    p_stay: Probability = 0.8
    #: The scripted §5.1 command: one level held for turn_duration_s at each turn time.
    turn_times_s: list[Annotated[float, Field(ge=0, le=1e7)]] = [150.0, 200.0]
    turn_levels: list[Point] = [(0.0, -3.5), (-3.5, 0.0)]
    turn_duration_s: Annotated[float, Field(gt=0, le=1e7)] = 4.0

    # --- RSSI sensing (Eq. 5)
    eta: Annotated[float, Field(ge=1.0, le=10.0)] = 3.0
    z0_db: (
        Annotated[float, Field(ge=-300.0, le=300.0)]
        | list[Annotated[float, Field(ge=-300.0, le=300.0)]]
    ) = 90.0
    sigma_v_db: Annotated[float, Field(gt=0, le=100.0)] = 4.0
    stations: str | list[Point] = "default"
    #: Share of missed RSSI readings; above 0.9 most windows have no measurement at all.
    p_miss: Annotated[float, Field(ge=0, le=0.9, allow_inf_nan=False)] = 0.0
    min_distance_m: Annotated[float, Field(gt=0, le=1e4)] = 1.0

    # --- filter initialisation (Eq. 9, Eq. 10) and the truth's initial state
    x0_hat: tuple[Finite, Finite, Finite, Finite, Finite, Finite] = EQ9_X0
    P0: list[list[float]] = [list(row) for row in EQ10_P0]
    #: "sampled": x_0 ~ N(x0_hat, P0) per realization (what a consistent filter assumes);
    #: "estimate": x_0 = x0_hat for every realization.
    truth_x0: Literal["sampled", "estimate"] = "sampled"

    # --- Monte Carlo
    runs: Annotated[int, Field(ge=1, le=1_000_000)] = 100
    duration_s: Annotated[float, Field(gt=0, le=1e7)] = 300.0
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 2016
    estimators: Annotated[list[str], Field(min_length=1)] = ["ekf"]
    particles: Annotated[int, Field(ge=MIN_PARTICLES, le=10_000_000)] = 1000
    #: Each estimator's own settings (``[estimator_params.pf] particles = 500``; the names
    #: an estimator takes: :func:`ugvnet.estimation.registry.settings`). Only for
    #: estimators in ``estimators``.
    estimator_params: dict[str, dict[str, Any]] = {}

    # --- performance indices
    #: Steps before this time are the transient: excluded from the tests and from the
    #: "after convergence" RMSE.
    transient_s: Annotated[float, Field(ge=0, le=1e7)] = 50.0
    wssr_window: Annotated[int, Field(ge=1, le=100_000)] = 20
    confidence: Annotated[float, Field(gt=0, lt=1)] = 0.95
    #: NEES/NIS verdict: at most this share of steps outside the pointwise band.
    max_outside_fraction: Probability = 0.10
    #: Speed-error convergence: the speed RMSE stays below factor x its late-run median for
    #: dwell_s seconds.
    convergence_factor: Annotated[float, Field(gt=1, le=1e6)] = 2.0
    convergence_dwell_s: Annotated[float, Field(ge=0, le=1e7)] = 10.0

    @field_validator("estimator_params")
    @classmethod
    def _known_estimator_params(
        cls, value: dict[str, dict[str, Any]], info: ValidationInfo
    ) -> dict[str, dict[str, Any]]:
        from ugvnet.estimation import registry

        estimators = info.data.get("estimators", [])
        for name, values in value.items():
            if name not in estimators:
                raise PydanticCustomError(
                    "estimator_params",
                    "settings for an estimator of this study: {names}",
                    {"names": ", ".join(estimators)},
                )
            try:
                registry.check_settings(name, values, f"estimator_params.{name}")
            except InputError as exc:
                raise PydanticCustomError(
                    "estimator_params",
                    "{field}: {allowed}",
                    {"field": exc.field, "allowed": exc.allowed},
                ) from None
        return value

    @field_validator("stations")
    @classmethod
    def _valid_stations(cls, value: str | list[Point]) -> str | list[Point]:
        if isinstance(value, str):
            if value not in LAYOUT_NAMES:
                raise ValueError(f"a layout name ({', '.join(LAYOUT_NAMES)}) or 3 to 7 (x, y)")
            return value
        if not 3 <= len(value) <= 7:
            raise ValueError(f"3 to 7 base stations (got {len(value)})")
        if len({tuple(p) for p in value}) != len(value):
            raise ValueError("distinct station positions")
        return value

    @field_validator("P0")
    @classmethod
    def _positive_definite(cls, value: list[list[float]]) -> list[list[float]]:
        P = np.asarray(value, dtype=float)
        if P.shape != (6, 6) or not np.isfinite(P).all():
            raise ValueError("a finite 6 x 6 matrix")
        if not np.allclose(P, P.T, rtol=1e-12, atol=0.0):
            raise ValueError("a symmetric matrix")
        try:
            np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            raise ValueError("a positive definite matrix") from None
        return value

    @field_validator("turn_levels")
    @classmethod
    def _one_level_per_turn(cls, value: list[Point], info) -> list[Point]:
        times = info.data.get("turn_times_s")
        if times is not None and len(times) != len(value):
            raise ValueError(f"one (ux, uy) level per turn time ({len(times)})")
        return value

    @field_validator("z0_db")
    @classmethod
    def _finite_z0(cls, value: float | list[float]) -> float | list[float]:
        if not np.isfinite(np.asarray(value, dtype=float)).all():
            raise ValueError("finite dB values")
        return value

    @field_validator("estimators")
    @classmethod
    def _known_estimators(cls, value: list[str]) -> list[str]:
        from ugvnet.estimation import registry

        allowed = registry.available()
        for name in value:
            if name not in allowed:
                raise ValueError(f"registered estimators ({', '.join(allowed)})")
        if len(set(value)) != len(value):
            raise ValueError("distinct estimator names")
        return value

    @model_validator(mode="after")
    def _one_z0_per_station(self) -> TrackingConfig:
        if isinstance(self.z0_db, list):
            count = station_count(self.stations)
            if len(self.z0_db) != count:
                raise InputError(
                    "z0_db", self.z0_db, f"one value, or one per base station ({count})"
                )
        return self

    @property
    def steps(self) -> int:
        """Number of measurement steps K = ceil(duration / T)."""
        return int(np.ceil(self.duration_s / self.period_s - 1e-9))


def station_count(stations: str | list[Point]) -> int:
    """Number of base stations of a layout name (``"default"``: 7, ``"default-N"``: N) or
    of an explicit list."""
    if isinstance(stations, str):
        return 7 if stations == "default" else int(stations.rsplit("-", 1)[1])
    return len(stations)


#: Named studies (``ugvnet track --preset NAME``): the fields each sets over the defaults.
#:
#: * ``paper`` - §5.1 as written: one noise-free track ("process noise is assumed to be
#:   zero": truth sigma_w = 0) started at x(0|0) of Eq. 9, so every realization has the same
#:   truth and the Monte Carlo is over the measurement noise only; the filter still assumes
#:   sigma_w = 0.5 (§5.1's parameter list).
#: * ``random-truth`` - every realization draws its own truth: x_0 from N(x(0|0), P(0|0)) and
#:   process noise sigma_w = 0.5 (a model consistent with the filter's assumptions); tracks
#:   drift up to kilometres from the stations.
TRACKING_PRESETS: dict[str, dict[str, object]] = {
    "paper": {"truth_sigma_w": 0.0, "truth_x0": "estimate"},
    "random-truth": {"truth_sigma_w": None, "truth_x0": "sampled"},
}


def load_tracking_config(
    path: str | None = None,
    preset: str | None = None,
    estimator_settings: dict[str, dict[str, Any]] | None = None,
    **overrides: Any,
) -> TrackingConfig:
    """TrackingConfig from a named preset (:data:`TRACKING_PRESETS`), then an optional TOML
    file, then ``overrides`` (None values ignored); ``estimator_settings`` are merged key by
    key into the file's ``estimator_params``."""
    data: dict[str, Any] = {}
    if preset is not None:
        if preset not in TRACKING_PRESETS:
            raise InputError("preset", preset, ", ".join(TRACKING_PRESETS))
        data.update(TRACKING_PRESETS[preset])
    data.update(read_toml(path, field="--config") if path is not None else {})
    data.update({k: v for k, v in overrides.items() if v is not None})
    if estimator_settings:
        merged = {k: dict(v) for k, v in (data.get("estimator_params") or {}).items()}
        for name, values in estimator_settings.items():
            merged.setdefault(name, {}).update(values)
        data["estimator_params"] = merged
    return build_model(TrackingConfig, data)
