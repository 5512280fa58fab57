"""One router as a foreground daemon on an interface (``ugvnet node``, and each node of
``ugvnet emulate``).

:func:`run_node` opens the TUN data plane on the interface, runs a
:class:`~ugvnet.live.driver.LiveDriver` until SIGINT or SIGTERM, logs route changes, then
removes what it created and (optionally) writes the driver's summary as JSON.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from ugvnet.config_io import StrictModel
from ugvnet.live.dataplane import TunDataPlane, interface_address
from ugvnet.live.driver import LiveDriver, frozen_heap
from ugvnet.routing import registry
from ugvnet.routing.aodv.messages import node_to_ipv4

log = logging.getLogger("ugvnet.live")


class NodeProtocol(StrictModel):
    """The routing protocol by registry name and its parameters."""

    name: str = "aodv"
    params: dict[str, Any] = Field(default_factory=dict)


class NodeConfig(StrictModel):
    """Configuration of one node daemon (``ugvnet node --config``, TOML).

    ``jitter_max_s``: broadcast jitter bound (s, RFC 5148). ``seed``: seed of the jitter
    generator. ``cbr_port``: UDP port whose packets are recorded as CBR (emulator metrics).
    ``tun_name``: name of the TUN device. ``realtime_priority``: 0 (default) runs the daemon
    as an ordinary process; 1-99 runs it under ``SCHED_RR`` with that priority, so that its
    timers fire on time on a busy host (needs CAP_SYS_NICE; the kernel's RT throttling
    still leaves 5 % of each CPU to other processes).
    """

    protocol: NodeProtocol = Field(default_factory=NodeProtocol)
    jitter_max_s: float = Field(0.010, ge=0, le=1.0)
    seed: int = Field(1, ge=0)
    cbr_port: int = Field(9, ge=1, le=65535)
    tun_name: str = Field("ugv0", min_length=1, max_length=15)
    realtime_priority: int = Field(0, ge=0, le=99)


def run_node(
    iface: str,
    config: NodeConfig,
    stats_out: Path | None = None,
    address: int | None = None,
) -> dict[str, Any]:
    """Run the daemon in the foreground until SIGINT/SIGTERM; return the driver summary.

    ``address`` defaults to the node index of ``iface``'s 10.0.0.0/16 address.
    """
    node = interface_address(iface) if address is None else address
    factory = registry.get(config.protocol.name)
    router = factory(node, config.protocol.params or None)
    plane = TunDataPlane(node, iface, config.tun_name)
    driver = LiveDriver(
        router,
        iface,
        plane,
        np.random.default_rng(config.seed),
        config.jitter_max_s,
        config.cbr_port,
        on_route_change=lambda line: log.info("%s %s", node_to_ipv4(node), line),
    )
    if config.realtime_priority:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(config.realtime_priority))
    plane.open()
    try:
        with frozen_heap():  # no full collection holds up the timers (driver.frozen_heap)
            asyncio.run(_serve(driver, iface, config.protocol.name))
    finally:
        plane.close()
        summary = driver.summary()
        if stats_out is not None:
            stats_out.write_text(json.dumps(summary))
    log.info("%s stopped; removed %s and its routing rules", node_to_ipv4(node), plane.tun_name)
    return summary


async def _serve(driver: LiveDriver, iface: str, protocol: str) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    log.info("%s on %s: %s, listening", node_to_ipv4(driver.address), iface, protocol)
    await driver.run(stop)
