"""AODV-LocPred (paper §4.2): contact-time routing, local forwarding on link breaks and,
beyond the paper, EKF-predicted link lifetimes.

Provides two protocols (entry points ``ugvnet.protocols``, :mod:`ugvnet.routing.registry`):

- ``locpred``: :class:`~.router.LocPredRouter` with :class:`~.router.LocPredParams`
  (options ranked by contact time, Eq. 7-8);
- ``locpred-let``: the same router with :class:`~.router.LocPredLetParams` (options ranked
  by predicted residual link lifetime, then contact time). It needs the node's own position
  estimates: :data:`REQUIRED_SERVICES` names the simulator service that provides them
  (:mod:`ugvnet.netsim.localization`); the factory carries it as ``required_services``.

A factory accepts ``None`` (defaults), a params object, or a plain dict (e.g.
``[protocol.params]`` of a TOML file), validated into the params class.
"""

from __future__ import annotations

from typing import Any

from ugvnet.config_io import build_model
from ugvnet.routing.locpred.router import LocPredLetParams, LocPredParams, LocPredRouter

__all__ = ["LocPredLetParams", "LocPredParams", "LocPredRouter", "REQUIRED_SERVICES"]

#: Services protocol ``locpred-let`` needs from the simulator (name -> default params).
REQUIRED_SERVICES: dict[str, dict[str, Any]] = {"localization": {}}


def _params(cls: type[LocPredParams], params: Any) -> LocPredParams:
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if isinstance(params, LocPredParams):  # e.g. LocPredParams given to locpred-let
        return cls(**params.model_dump())
    return build_model(cls, dict(params), prefix="protocol.params")


class _Factory:
    """A registry factory: ``factory(address, params) -> LocPredRouter``."""

    def __init__(self, cls: type[LocPredParams], required_services: dict[str, dict[str, Any]]):
        self.params_class = cls
        self.required_services = required_services
        self._cache: tuple[Any, LocPredParams] | None = None

    def __call__(self, address: int, params: Any = None) -> LocPredRouter:
        # Validate once per run, not once per node (the same object comes for every node).
        if self._cache is None or self._cache[0] is not params:
            self._cache = (params, _params(self.params_class, params))
        return LocPredRouter(address, self._cache[1])


locpred_factory = _Factory(LocPredParams, {})
locpred_let_factory = _Factory(LocPredLetParams, REQUIRED_SERVICES)
