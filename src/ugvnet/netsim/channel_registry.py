"""Channel models by name, from entry-point group ``ugvnet.channels`` (:mod:`ugvnet.plugins`).

An entry point names a function ``(ChannelConfig) -> Channel``
(:mod:`ugvnet.netsim.channel`). A leaf module, so that the configuration can check
``channel.model`` without importing the channel models.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from ugvnet.plugins import CHANNELS, Registry

if TYPE_CHECKING:
    from ugvnet.netsim.channel import Channel
    from ugvnet.netsim.config import ChannelConfig

ChannelFactory = Callable[["ChannelConfig"], "Channel"]

#: The channel registry (``channel.model``).
CHANNEL_REGISTRY: Registry[ChannelFactory] = Registry(CHANNELS, "channel.model", "channel")
