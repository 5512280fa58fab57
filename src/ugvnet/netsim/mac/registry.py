"""The MACs by name: the only list of them (config validation, CLI help and campaigns ask
here). A new MAC is one file in this package plus one entry in :data:`MACS`.

Every factory is called as ``factory(kernel, topology, channel, link_config, rng, metrics,
propagation_speed_mps, pcap)`` and returns a :class:`~ugvnet.netsim.frame.LinkLayer`; it
also has ``search_radius_m(link_config, channel)``, the farthest distance (m) at which the
MAC must find other nodes (the neighbour grid is sized for it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ugvnet.errors import InputError

MacFactory = Callable[..., Any]


def _ideal() -> MacFactory:
    from ugvnet.netsim.mac.ideal import IdealMac

    return IdealMac


def _csma() -> MacFactory:
    from ugvnet.netsim.mac.csma import CsmaMac

    return CsmaMac


def _dcf() -> MacFactory:
    from ugvnet.netsim.mac.dcf import DcfMac

    return DcfMac


#: name -> loader of the factory (loaded on use, so validating a configuration does not
#: import the simulator).
MACS: dict[str, Callable[[], MacFactory]] = {"ideal": _ideal, "csma": _csma, "dcf": _dcf}

#: Deprecated names still accepted: old name -> current name.
ALIASES: dict[str, str] = {"none": "ideal"}


def available() -> list[str]:
    """The MAC names, sorted."""
    return sorted(MACS)


def canonical(name: str) -> str | None:
    """The registered name ``name`` stands for (aliases resolved), or None if unknown."""
    name = ALIASES.get(name, name)
    return name if name in MACS else None


def get(name: str) -> MacFactory:
    """The factory of MAC ``name``; :class:`InputError` if unknown."""
    key = canonical(name)
    if key is None:
        raise InputError("link.mac", name, f"one of {', '.join(available())}")
    return MACS[key]()
