"""ugvnet: reliable routing for tactical unmanned-ground-vehicle ad hoc networks.

Implements and extends Thulasiraman, Clark & Beach (2016), "Applying location estimation
for reliable routing in tactical unmanned ground vehicle networks".

The notebook API (:mod:`ugvnet.api`): ``ugvnet.simulate(...)``, ``ugvnet.track(...)`` and
``ugvnet.campaign(...)``; imported on first use so that ``import ugvnet`` stays light.
"""

from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("ugvnet")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"

__all__ = ["__version__", "campaign", "simulate", "track"]

_API = ("simulate", "track", "campaign", "SimulationRun", "TrackingRun", "CampaignRun")


def __getattr__(name: str) -> Any:
    if name in _API:
        from ugvnet import api

        return getattr(api, name)
    raise AttributeError(f"module 'ugvnet' has no attribute {name!r}")
