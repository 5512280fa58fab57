"""Per-node services: periodic side processes that feed events to the routers.

A service (for example on-board localization, :mod:`ugvnet.netsim.localization`) is called
on its own periodic timer with the simulated time and the *true* state of every node, and
returns events for chosen nodes' routers (typically one
:class:`~ugvnet.routing.base.LocationEstimate` per node). The simulator knows nothing else
about it: adding a service is one module plus one entry point in group ``ugvnet.services``
(:mod:`ugvnet.plugins`).

Contract (all times in seconds, positions in metres, velocities in m/s):

1. ``factory(params: dict, context: ServiceContext) -> NodeService`` builds it; ``context``
   has the node count, the area, the duration and the service's own seeded generator.
2. ``service.period_s`` and ``service.start_s``: the simulator calls
   ``service.step(now, positions (N, 2), velocities (N, 2))`` at ``start_s``,
   ``start_s + period_s``, ... up to the run's duration.
3. ``step`` returns an iterable of ``(node, event)``; each event is handed to that node's
   router at ``now`` in the order returned, and the router's actions are carried out.
4. At the end ``service.metrics(routers)`` returns a JSON-able dict stored in the run's
   metrics under ``services.<name>`` (``routers`` lets it compare predictions with truth).

Ordering: a service step and a router event at the same instant run in the order they were
scheduled (the kernel's FIFO tie-break). The routers are started (at t = 0) before any
service step is scheduled, so a step at t = 0 reaches routers that are already running.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel

from ugvnet.config_io import build_model
from ugvnet.plugins import SERVICES, Registry
from ugvnet.routing.base import Event, Router


@dataclass(frozen=True)
class ServiceContext:
    """What a service factory may use: the scenario and its own random stream."""

    n_nodes: int
    width_m: float
    height_m: float
    duration_s: float
    rng: np.random.Generator


class NodeService(ABC):
    """A periodic per-node process (see the module docstring for the contract)."""

    name: str = "service"
    period_s: float = 1.0
    start_s: float = 0.0

    @abstractmethod
    def step(
        self, now_s: float, positions_m: np.ndarray, velocities_mps: np.ndarray
    ) -> Iterable[tuple[int, Event]]:
        """Advance to ``now_s`` given the true ``(N, 2)`` positions and velocities; return
        ``(node, event)`` pairs for the routers."""

    def metrics(self, routers: Sequence[Router]) -> dict[str, Any]:
        """Statistics of the service at the end of the run (JSON-able)."""
        return {}


ServiceFactory = Callable[[dict[str, Any], ServiceContext], NodeService]

#: The service registry (``[[services]] name``).
SERVICE_REGISTRY: Registry[ServiceFactory] = Registry(SERVICES, "services.name", "service")


def register(name: str, factory: ServiceFactory, schema: type[BaseModel] | None = None) -> None:
    """Make ``factory`` available as service ``name`` in this process only (see
    :meth:`ugvnet.plugins.Registry.register`); ``schema`` (optional) becomes its
    ``params_schema``, the pydantic model of its ``params`` checked by :func:`check_params`."""
    if schema is not None:
        factory.params_schema = schema  # type: ignore[attr-defined]
    SERVICE_REGISTRY.register(name, factory)


def check_params(name: str, params: dict[str, Any]) -> None:
    """Validate the ``params`` of service ``name`` against its factory's ``params_schema``
    (if it has one); :class:`InputError` names ``params.<key>``."""
    schema = getattr(get(name), "params_schema", None)
    if schema is not None:
        build_model(schema, dict(params), prefix="params")


def available() -> list[str]:
    """Names of every registered service."""
    return SERVICE_REGISTRY.available()


def get(name: str) -> ServiceFactory:
    """The factory for service ``name``; :class:`InputError` listing the names if unknown."""
    return SERVICE_REGISTRY.get(name)
