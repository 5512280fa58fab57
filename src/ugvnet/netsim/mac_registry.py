"""The MACs by name, from entry-point group ``ugvnet.mac`` (:mod:`ugvnet.plugins`): the only
list of them (config validation, CLI help and campaigns ask here). A new MAC is one file in
:mod:`ugvnet.netsim.mac` plus one entry point.

A leaf module beside :mod:`ugvnet.netsim.mac` rather than inside it, so that the
configuration (and the real-time driver, which reads it) can check ``link.mac`` without
importing the MACs and the event kernel they run on.

Every factory is called as ``factory(kernel, topology, channel, link_config, rng, metrics,
propagation_speed_mps, pcap)`` and returns a :class:`~ugvnet.netsim.frame.LinkLayer`; it
also has ``search_radius_m(link_config, channel)``, the farthest distance (m) at which the
MAC must find other nodes (the neighbour grid is sized for it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from ugvnet.errors import InputError
from ugvnet.plugins import MAC, Registry

if TYPE_CHECKING:
    import numpy as np

    from ugvnet.netsim.channel import Channel
    from ugvnet.netsim.config import LinkConfig
    from ugvnet.netsim.frame import FrameRecorder, LinkLayer
    from ugvnet.netsim.kernel import Kernel
    from ugvnet.netsim.metrics import MetricsCollector
    from ugvnet.netsim.topology import PositionTable


class MacFactory(Protocol):
    """What an entry point of group ``ugvnet.mac`` names (a MAC class, module docs)."""

    def __call__(
        self,
        kernel: Kernel,
        topology: PositionTable,
        channel: Channel,
        link: LinkConfig,
        rng: np.random.Generator,
        metrics: MetricsCollector,
        propagation_speed_mps: float,
        pcap: FrameRecorder | None = None,
    ) -> LinkLayer: ...

    def search_radius_m(self, link: LinkConfig, channel: Channel) -> float:
        """Farthest distance (m) at which the MAC must find other nodes."""
        ...


#: The MAC registry (``link.mac``); an entry point is imported when first looked up.
MAC_REGISTRY: Registry[MacFactory] = Registry(MAC, "link.mac", "MAC")

#: Deprecated names still accepted: old name -> current name.
ALIASES: dict[str, str] = {"none": "ideal"}


def available() -> list[str]:
    """The MAC names, sorted (imports no MAC)."""
    return MAC_REGISTRY.available()


def canonical(name: str) -> str | None:
    """The registered name ``name`` stands for (aliases resolved), or None if unknown."""
    name = ALIASES.get(name, name)
    return name if name in MAC_REGISTRY.available() else None


def validate(name: str) -> str:
    """The canonical name of ``name`` for a configuration validator; ``ValueError`` (which
    pydantic reports with the field) listing the MACs if unknown."""
    key = canonical(name)
    if key is None:
        raise ValueError(f"unknown MAC {name!r}; one of {', '.join(available())}")
    return key


def get(name: str) -> MacFactory:
    """The factory of MAC ``name``; :class:`InputError` if unknown."""
    key = canonical(name)
    if key is None:
        raise InputError("link.mac", name, f"one of {', '.join(available())}")
    return MAC_REGISTRY.get(key)
