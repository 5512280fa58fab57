"""Shared fixtures of the live tests: skip without root/netns, a unique run id per test, and
the host state (namespaces, links, nftables ruleset) that every exit must leave as it was."""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid

import pytest


def _netns_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "live tests need root (network namespaces)"
    for module in ("pyroute2", "pytun"):
        try:
            __import__(module)
        except ImportError:
            return f"live tests need {module} (pip install '.[live]')"
    for tool in ("ip", "nft"):
        if shutil.which(tool) is None:
            return f"live tests need the {tool} command"
    name = f"ugvprobe{uuid.uuid4().hex[:8]}"
    done = subprocess.run(["ip", "netns", "add", name], capture_output=True, text=True)
    if done.returncode != 0:
        return f"network namespaces unavailable: {done.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", name], check=True)
    return None


NETNS_SKIP = _netns_unavailable()
needs_netns = pytest.mark.skipif(NETNS_SKIP is not None, reason=NETNS_SKIP or "")


# namespaces that parallel tests create and remove on their own: other emulator runs, and
# the short-lived probe of the skip check above (another pytest process may be importing it)
TRANSIENT_NETNS_PREFIXES = ("ugvemu-", "ugvprobe")


def host_state(exclude_prefixes: tuple[str, ...] = TRANSIENT_NETNS_PREFIXES) -> dict[str, str]:
    """The host's namespaces (except those of other tests, which run in parallel), links
    and nftables ruleset, as text."""
    names = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    names = "\n".join(
        sorted(line for line in names.splitlines() if not line.startswith(exclude_prefixes))
    )
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    # the link list without counters or the ever-changing alias of other tests' probes
    links = "\n".join(sorted(line.split(":")[1].strip() for line in links.splitlines()))
    ruleset = subprocess.run(["nft", "list", "ruleset"], capture_output=True, text=True).stdout
    return {"netns": names, "links": links, "nft": ruleset}


@pytest.fixture
def run_id() -> str:
    """A run id unique to this test (parallel-safe namespace names)."""
    return "t" + uuid.uuid4().hex[:10]


@pytest.fixture
def clean_host(run_id):
    """Assert that the host looks the same after the test and nothing of the run is left."""
    before = host_state()
    yield before
    from ugvnet.live.emulate import list_run_namespaces

    assert list_run_namespaces(run_id) == []
    assert host_state() == before
