"""Routing protocols by name, from entry-point group ``ugvnet.protocols``
(:mod:`ugvnet.plugins`): adding a protocol is one module plus one entry point.

A factory takes ``(address, params)`` and returns a :class:`~ugvnet.routing.base.Router`;
``params`` is the protocol's own parameter object, a plain mapping of its fields
(``[protocol.params]``) or None for its defaults. A factory may carry
``required_services`` (service name -> default params) for the simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ugvnet.plugins import PROTOCOLS, Registry
from ugvnet.routing.base import Router

RouterFactory = Callable[[int, Any], Router]

#: The protocol registry; :func:`get` and :func:`available` are its two common questions.
PROTOCOL_REGISTRY: Registry[RouterFactory] = Registry(PROTOCOLS, "protocol", "protocol")


def register(name: str, factory: RouterFactory) -> None:
    """Make ``factory`` available as protocol ``name`` in this process only (see
    :meth:`ugvnet.plugins.Registry.register`)."""
    PROTOCOL_REGISTRY.register(name, factory)


def available() -> list[str]:
    """Names of every registered protocol."""
    return PROTOCOL_REGISTRY.available()


def get(name: str) -> RouterFactory:
    """The factory for protocol ``name``; :class:`InputError` listing the names if unknown."""
    return PROTOCOL_REGISTRY.get(name)
