"""Mobility models by name: adding a model is one module plus one ``register`` call.

A factory is called as ``factory(n_nodes, area, duration_s, rng, **params)`` and returns a
:class:`~ugvnet.mobility.base.NodeMobility`. Its keyword parameters (after the four common
ones) are the model's own options; :func:`build` rejects any other key with an
:class:`~ugvnet.errors.InputError` that lists the allowed ones. A model registered with a
parameter schema (a :class:`~ugvnet.config_io.StrictModel`) has every value type- and
range-checked by :func:`check_params` before anything is built.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from ugvnet.config_io import StrictModel, build_model
from ugvnet.errors import InputError
from ugvnet.mobility.base import NodeMobility
from ugvnet.mobility.gauss_markov import Area, GaussMarkovModel, MarkovCommand, validate_area
from ugvnet.mobility.gauss_markov_mobility import GaussMarkovMobility
from ugvnet.mobility.ns2_trace import TraceMobility
from ugvnet.mobility.random_waypoint import RandomWaypoint
from ugvnet.mobility.static import StaticMobility

MobilityFactory = Callable[..., NodeMobility]

_COMMON = ("n_nodes", "area", "duration_s", "rng")
_FACTORIES: dict[str, MobilityFactory] = {}
_SCHEMAS: dict[str, type[StrictModel]] = {}


def register(name: str, factory: MobilityFactory, schema: type[StrictModel] | None = None) -> None:
    """Make ``factory`` available as mobility model ``name``; ``schema`` (optional) is the
    pydantic model of its parameters, whose field names are the factory's keywords."""
    _FACTORIES[name] = factory
    if schema is not None:
        _SCHEMAS[name] = schema
    else:
        _SCHEMAS.pop(name, None)


def available() -> list[str]:
    """Names of every registered mobility model."""
    return sorted(_FACTORIES)


def get(name: str) -> MobilityFactory:
    """The factory for model ``name``; :class:`InputError` listing the names if unknown."""
    try:
        return _FACTORIES[name]
    except KeyError:
        raise InputError("mobility", name, "one of " + ", ".join(available())) from None


def parameters(name: str) -> list[str]:
    """The model-specific parameter names that :func:`build` accepts for ``name``."""
    sig = inspect.signature(get(name))
    return [p for p in sig.parameters if p not in _COMMON]


def build(
    name: str,
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    **params: Any,
) -> NodeMobility:
    """Build mobility model ``name`` for ``n_nodes`` nodes in ``area`` over ``duration_s``.

    ``params`` are the model's own options (see :func:`parameters`); an unknown key raises
    :class:`InputError` naming ``mobility.<key>`` and the allowed keys.
    """
    factory = get(name)
    params = check_params(name, params)
    return factory(n_nodes, validate_area(area, "mobility.area"), duration_s, rng, **params)


def check_params(name: str, params: dict[str, Any]) -> dict[str, Any]:
    """Validate the parameters of model ``name``: unknown keys, and (with a schema) types
    and ranges. Returns them as keyword arguments; :class:`InputError` names
    ``mobility.<key>``."""
    allowed = parameters(name)
    for key, value in params.items():
        if key not in allowed:
            raise InputError(
                f"mobility.{key}",
                value,
                f"a parameter of mobility {name!r}: " + (", ".join(allowed) or "(none)"),
            )
    schema = _SCHEMAS.get(name)
    if schema is None:
        return dict(params)
    checked = build_model(schema, dict(params), prefix="mobility")
    return {key: getattr(checked, key) for key in params}


# --------------------------------------------------------------------------- parameters

#: Fastest node speed accepted, m/s (ten times a rifle bullet's; ground vehicles need 45).
MAX_SPEED_MPS = 1000.0
Speed = Annotated[float, Field(gt=0, le=MAX_SPEED_MPS)]
Coordinate = Annotated[float, Field(ge=-1e7, le=1e7)]


def _ordered(value: float | tuple[float, float], field: str) -> None:
    if isinstance(value, tuple) and value[0] > value[1]:
        raise InputError(field, value, "(low, high) with low <= high")


class RandomWaypointParams(StrictModel):
    """``rwp``: speed in m/s (a constant or a (low, high) range), pause in s."""

    speed_mps: Speed | tuple[Speed, Speed] = 45.0
    pause_s: float = Field(0.0, ge=0, le=1e6)
    steady_state: bool = False

    @model_validator(mode="after")
    def _range(self) -> RandomWaypointParams:
        _ordered(self.speed_mps, "speed_mps")
        return self


class GaussMarkovParams(StrictModel):
    """``gauss-markov``: the Eq. 1-3 model (T in s, sigma_w in m/s^2, vmax in m/s)."""

    T: float = Field(0.5, ge=1e-3, le=60.0)
    alpha: float = Field(0.6, ge=0, le=1)
    sigma_w: float = Field(0.5, ge=0, le=100.0)
    vmax: Speed | None = 45.0
    p_stay: float = Field(0.8, ge=0, le=1)
    initial_speed_mps: (
        Annotated[float, Field(ge=0, le=MAX_SPEED_MPS)]
        | tuple[
            Annotated[float, Field(ge=0, le=MAX_SPEED_MPS)],
            Annotated[float, Field(ge=0, le=MAX_SPEED_MPS)],
        ]
    ) = 45.0

    @model_validator(mode="after")
    def _range(self) -> GaussMarkovParams:
        _ordered(self.initial_speed_mps, "initial_speed_mps")
        return self


class StaticParams(StrictModel):
    """``static``: explicit (x, y) positions in metres, or None for uniform ones."""

    positions: list[tuple[Coordinate, Coordinate]] | None = None


class TraceParams(StrictModel):
    """``trace``: the ns-2 setdest file."""

    path: Annotated[str, Field(min_length=1)] | None = None


# --------------------------------------------------------------------------- built-ins


def _rwp(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    speed_mps: float | tuple[float, float] = 45.0,
    pause_s: float = 0.0,
    steady_state: bool = False,
) -> NodeMobility:
    return RandomWaypoint(n_nodes, rng, duration_s, area, speed_mps, pause_s, steady_state)


def _gauss_markov(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    T: float = 0.5,
    alpha: float = 0.6,
    sigma_w: float = 0.5,
    vmax: float | None = 45.0,
    p_stay: float = 0.8,
    initial_speed_mps: float | tuple[float, float] = 45.0,
) -> NodeMobility:
    model = GaussMarkovModel(
        T=T,
        alpha=alpha,
        sigma_w=sigma_w,
        vmax=vmax,
        command=MarkovCommand.uniform_switching(p_stay=p_stay),
    )
    return GaussMarkovMobility(n_nodes, rng, duration_s, area, model, initial_speed_mps)


def _static(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    positions: list[tuple[float, float]] | None = None,
) -> NodeMobility:
    if positions is None:
        return StaticMobility.uniform(rng, n_nodes, area, duration_s)
    mob = StaticMobility(np.asarray(positions, dtype=float), duration_s)
    if mob.n_nodes != n_nodes:
        raise InputError("mobility.positions", positions, f"{n_nodes} (x, y) positions")
    return mob


def _trace(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    path: str | Path | None = None,
) -> NodeMobility:
    if path is None:
        raise InputError("mobility.path", None, "the path of an ns-2 setdest trace file")
    return TraceMobility.from_file(path, n_nodes=n_nodes, duration_s=duration_s)


register("rwp", _rwp, RandomWaypointParams)
register("gauss-markov", _gauss_markov, GaussMarkovParams)
register("static", _static, StaticParams)
register("trace", _trace, TraceParams)
