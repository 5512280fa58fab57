"""Mobility models by name, from entry-point group ``ugvnet.mobility`` (:mod:`ugvnet.plugins`):
adding a model is one module plus one entry point.

A factory is called as ``factory(n_nodes, area, duration_s, rng, **params)`` and returns a
:class:`~ugvnet.mobility.base.NodeMobility`. Its keyword parameters (after the four common
ones) are the model's own options; :func:`build` rejects any other key with an
:class:`~ugvnet.errors.InputError` that lists the allowed ones.

A factory may carry two optional attributes that map the generic speed settings (``ugvnet
simulate --speed/--pause``, a campaign's ``mobility.speed_mps``/``pause_s``) to its own
parameters: ``speed_parameter`` (default ``"speed_mps"`` if the factory accepts it) and
``campaign_params(speed_mps, pause_s) -> dict`` (default: the speed and ``pause_s``
parameters the factory accepts). A third optional attribute, ``params_schema`` (a
:class:`~ugvnet.config_io.StrictModel` whose field names are the factory's keywords), has
every value type- and range-checked by :func:`check_params` before anything is built.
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
from ugvnet.plugins import MOBILITY, Registry

MobilityFactory = Callable[..., NodeMobility]

_COMMON = ("n_nodes", "area", "duration_s", "rng")

#: The mobility registry.
MOBILITY_REGISTRY: Registry[MobilityFactory] = Registry(MOBILITY, "mobility", "mobility model")


def register(name: str, factory: MobilityFactory, schema: type[StrictModel] | None = None) -> None:
    """Make ``factory`` available as mobility model ``name`` in this process only (see
    :meth:`ugvnet.plugins.Registry.register`); ``schema`` (optional) becomes its
    ``params_schema``."""
    if schema is not None:
        factory.params_schema = schema  # type: ignore[attr-defined]
    MOBILITY_REGISTRY.register(name, factory)


def available() -> list[str]:
    """Names of every registered mobility model."""
    return MOBILITY_REGISTRY.available()


def get(name: str) -> MobilityFactory:
    """The factory for model ``name``; :class:`InputError` listing the names if unknown."""
    return MOBILITY_REGISTRY.get(name)


def parameters(name: str) -> list[str]:
    """The model-specific parameter names that :func:`build` accepts for ``name``."""
    sig = inspect.signature(get(name))
    return [p for p in sig.parameters if p not in _COMMON]


def speed_parameter(name: str) -> str | None:
    """The parameter of model ``name`` that a generic speed (m/s) sets, or None if it has
    none (``--speed`` is then refused)."""
    factory = get(name)
    default = "speed_mps" if "speed_mps" in parameters(name) else None
    return getattr(factory, "speed_parameter", default)


def campaign_params(name: str, speed_mps: float, pause_s: float) -> dict[str, Any]:
    """Model ``name``'s parameters for a campaign's generic ``speed_mps`` and ``pause_s``."""
    factory = get(name)
    hook = getattr(factory, "campaign_params", None)
    if hook is not None:
        return dict(hook(speed_mps, pause_s))
    params: dict[str, Any] = {}
    speed = speed_parameter(name)
    if speed is not None:
        params[speed] = speed_mps
    if "pause_s" in parameters(name):
        params["pause_s"] = pause_s
    return params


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
    schema = getattr(get(name), "params_schema", None)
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


def build_rwp(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    speed_mps: float | tuple[float, float] = 45.0,
    pause_s: float = 0.0,
    steady_state: bool = False,
) -> NodeMobility:
    """Random Waypoint (:class:`RandomWaypoint`); speeds in m/s, pauses in s."""
    return RandomWaypoint(n_nodes, rng, duration_s, area, speed_mps, pause_s, steady_state)


def build_gauss_markov(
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
    """Gauss-Markov nodes (Eq. 1-3) with uniformly switching Markov commands."""
    model = GaussMarkovModel(
        T=T,
        alpha=alpha,
        sigma_w=sigma_w,
        vmax=vmax,
        command=MarkovCommand.uniform_switching(p_stay=p_stay),
    )
    return GaussMarkovMobility(n_nodes, rng, duration_s, area, model, initial_speed_mps)


def build_static(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    positions: list[tuple[float, float]] | None = None,
) -> NodeMobility:
    """Static nodes at ``positions`` (metres), or uniformly placed if None."""
    if positions is None:
        return StaticMobility.uniform(rng, n_nodes, area, duration_s)
    mob = StaticMobility(np.asarray(positions, dtype=float), duration_s)
    if mob.n_nodes != n_nodes:
        raise InputError("mobility.positions", positions, f"{n_nodes} (x, y) positions")
    return mob


def build_trace(
    n_nodes: int,
    area: Area,
    duration_s: float,
    rng: np.random.Generator,
    path: str | Path | None = None,
) -> NodeMobility:
    """Motion read from the ns-2 ``setdest`` trace file at ``path``."""
    if path is None:
        raise InputError("mobility.path", None, "the path of an ns-2 setdest trace file")
    return TraceMobility.from_file(path, n_nodes=n_nodes, duration_s=duration_s)


build_gauss_markov.speed_parameter = "initial_speed_mps"  # type: ignore[attr-defined]
# A campaign's speed is both the initial speed and the cap of the Gauss-Markov velocity.
build_gauss_markov.campaign_params = lambda speed_mps, pause_s: {  # type: ignore[attr-defined]
    "initial_speed_mps": speed_mps,
    "vmax": max(speed_mps, 1e-9),
}

build_rwp.params_schema = RandomWaypointParams  # type: ignore[attr-defined]
build_gauss_markov.params_schema = GaussMarkovParams  # type: ignore[attr-defined]
build_static.params_schema = StaticParams  # type: ignore[attr-defined]
build_trace.params_schema = TraceParams  # type: ignore[attr-defined]
