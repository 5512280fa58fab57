"""Estimators by name, from entry-point group ``ugvnet.estimators`` (:mod:`ugvnet.plugins`):
adding an estimator is one module plus one entry point.

A factory is called as ``factory(transition, measurement, *, rng, options)`` and returns an
:class:`~ugvnet.estimation.base.Estimator`:

- ``transition``: the filter's :class:`~ugvnet.estimation.base.LinearTransition` (known or
  unknown command, see :func:`ugvnet.estimation.models.gauss_markov_transition`);
- ``measurement``: a :class:`~ugvnet.estimation.base.MeasurementModel`;
- ``rng``: a seeded :class:`numpy.random.Generator`, the estimator's only randomness
  (particle filters); deterministic filters ignore it;
- ``options``: :class:`EstimatorOptions`, what some estimators need beyond the two models
  (particle count; the command chain for multiple-model filters; ``extra``: the
  estimator's own settings, whose names the factory declares in its ``settings`` attribute,
  see :func:`settings`).

A factory may set ``batch_invariant = True`` (:func:`batch_invariant`): each realization's
result does not depend on which others share the batch, which the chunked summary study
needs.

A module is imported when one of its estimators is first looked up; an import error inside it
propagates.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from ugvnet.errors import InputError
from ugvnet.estimation.base import Estimator, LinearTransition, MeasurementModel
from ugvnet.plugins import ESTIMATORS, Registry

EstimatorFactory = Callable[..., Estimator]

#: The estimator registry.
ESTIMATOR_REGISTRY: Registry[EstimatorFactory] = Registry(ESTIMATORS, "estimators", "estimator")


@dataclass(frozen=True)
class EstimatorOptions:
    """What an estimator may need beyond the transition and measurement models.

    Attributes
    ----------
    particles:
        Number of particles for particle filters (>= 1).
    command:
        ``"known"`` when the transition's G u_k carries the command, ``"unknown"`` when the
        command is folded into the noise.
    known_transition:
        The transition with the command as a known input (F, Q = process noise only, G the
        command gain); multiple-model filters build one mode per command level from it
        (mode j: offset = G @ command_levels[j]). None when not applicable.
    command_levels:
        Command levels, shape (L, c), or None.
    command_transition:
        Row-stochastic (L, L) transition matrix of the command chain, or None.
    command_initial:
        Initial level probabilities (L,), or None.
    extra:
        Estimator-specific settings by name (read-only mapping).
    """

    particles: int = 1000
    command: Literal["known", "unknown"] = "unknown"
    known_transition: LinearTransition | None = None
    command_levels: np.ndarray | None = None
    command_transition: np.ndarray | None = None
    command_initial: np.ndarray | None = None
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


def register(name: str, factory: EstimatorFactory) -> None:
    """Make ``factory`` available as estimator ``name`` in this process only (see
    :meth:`ugvnet.plugins.Registry.register`)."""
    ESTIMATOR_REGISTRY.register(name, factory)


def available() -> list[str]:
    """Names of every registered estimator, sorted."""
    return ESTIMATOR_REGISTRY.available()


def get(name: str) -> EstimatorFactory:
    """The factory for estimator ``name``; :class:`InputError` listing the names if unknown."""
    return ESTIMATOR_REGISTRY.get(name)


def settings(name: str) -> tuple[str, ...]:
    """The names of estimator ``name``'s own settings (``EstimatorOptions.extra`` keys;
    ``[estimator_params.<name>]`` in a tracking TOML file), declared by its factory."""
    return tuple(getattr(get(name), "settings", ()))


def batch_invariant(name: str) -> bool:
    """Whether estimator ``name`` gives each realization the result it would get alone (or
    in any other batch): its factory sets ``batch_invariant = True``. A filter that draws
    random numbers for the whole batch from one generator (a particle filter) does not, so
    the chunked ``summary`` study (:func:`ugvnet.estimation.study.run_tracking_study`)
    refuses it."""
    return bool(getattr(get(name), "batch_invariant", False))


def check_settings(name: str, values: Mapping[str, Any], field: str) -> None:
    """InputError naming ``<field>.<key>`` for a key that estimator ``name`` does not take."""
    allowed = settings(name)
    for key, value in values.items():
        if key not in allowed:
            raise InputError(
                f"{field}.{key}",
                value,
                f"a setting of estimator {name!r}: " + (", ".join(allowed) or "(none)"),
            )


def create(
    name: str,
    transition: LinearTransition,
    measurement: MeasurementModel,
    *,
    rng: np.random.Generator,
    options: EstimatorOptions | None = None,
) -> Estimator:
    """Build estimator ``name`` from the two models; a key of ``options.extra`` that the
    estimator does not declare (:func:`settings`) is an :class:`InputError`."""
    options = options if options is not None else EstimatorOptions()
    check_settings(name, options.extra, "estimator_params." + name)
    return get(name)(transition, measurement, rng=rng, options=options)
