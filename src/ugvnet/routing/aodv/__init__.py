"""AODV (RFC 3561) as a sans-IO router: :class:`AodvRouter` with :class:`AodvParams`.

Protocol ``"aodv"`` (entry point ``ugvnet.protocols``: :func:`make_router`) accepts an
:class:`AodvParams`, a plain mapping of its fields (``[protocol.params]`` of a configuration
file; a bad value raises :class:`~ugvnet.errors.InputError` naming
``protocol.params.<field>``) or None for the RFC defaults. See docs/aodv.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ugvnet.config_io import build_model
from ugvnet.routing.aodv.messages import (
    Extension,
    MessageError,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    decode,
    encode,
    ipv4_to_node,
    node_to_ipv4,
)
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter


def coerce_params(params: Any) -> AodvParams:
    """An :class:`AodvParams` from None, a mapping of field values, or an instance."""
    if params is None:
        return AodvParams()
    if isinstance(params, AodvParams):
        return params
    if isinstance(params, Mapping):
        return build_model(AodvParams, dict(params), "protocol.params")
    raise TypeError(
        f"AODV params must be AodvParams, a mapping or None, not {type(params).__name__}"
    )


def make_router(address: int, params: Any = None) -> AodvRouter:
    """The ``aodv`` protocol's registry factory: an :class:`AodvRouter` for ``address``."""
    return AodvRouter(address, coerce_params(params))


__all__ = [
    "AodvParams",
    "AodvRouter",
    "Extension",
    "MessageError",
    "Rerr",
    "Rrep",
    "RrepAck",
    "Rreq",
    "coerce_params",
    "decode",
    "encode",
    "make_router",
    "ipv4_to_node",
    "node_to_ipv4",
]
