"""A router that raises stops its driver: ``LiveDriver.run`` ends with ``RouterFailure``
and leaves no timer or socket behind (asyncio alone would log and go on serving)."""

from __future__ import annotations

import asyncio
import subprocess

import numpy as np
import pytest
from tests.live.conftest import needs_netns

pytestmark = needs_netns


def test_router_exception_ends_run_with_router_failure(run_id):
    from ugvnet.live.driver import LiveDriver, RouterFailure
    from ugvnet.routing import registry
    from ugvnet.routing.base import TimerExpired

    router = registry.get("aodv")(0, {"hello_mode": "all"})
    handle = router.handle

    def failing_handle(now, event):
        if isinstance(event, TimerExpired) and event.key == ("hello",):
            raise ValueError("bad hello")
        return handle(now, event)

    router.handle = failing_handle
    name = f"ugvemu-{run_id}-d"
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        subprocess.run(["ip", "-n", name, "link", "set", "lo", "up"], check=True)
        driver = LiveDriver(router, "lo", None, np.random.default_rng(1), netns=name)

        async def serve() -> None:
            stop = asyncio.Event()
            # the first Hello timer is due at once; a clean stop would come only at 10 s
            asyncio.get_running_loop().call_later(10.0, stop.set)
            await driver.run(stop)

        expected = r"node 0: router failed: ValueError\('bad hello'\)"
        with pytest.raises(RouterFailure, match=expected):
            asyncio.run(asyncio.wait_for(serve(), 5.0))
        assert isinstance(driver.failure, ValueError)
        assert driver.timers == {}
        assert driver.summary()["timers_fired"] == 1
    finally:
        subprocess.run(["ip", "netns", "del", name], check=True)
