"""Acceptance of issue 15 item 1: an installed plug-in adds a protocol and a mobility model.

A tiny distribution is written into a temporary folder (a package plus a ``*.dist-info``
with ``entry_points.txt``) and put on ``sys.path`` of subprocesses through ``PYTHONPATH``,
which is exactly what ``pip install`` of a plug-in leaves behind. Nothing in ugvnet names
it, yet ``ugvnet simulate`` and a campaign (two worker processes, then Dask) run it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ugvnet.experiments.store import ResultStore

SRC = Path(__file__).resolve().parents[1] / "src"

PLUGIN = '''
"""A demo plug-in: AODV that counts the events it handles, nodes parked on a line."""

import numpy as np

from ugvnet.mobility.static import StaticMobility
from ugvnet.routing.aodv import AodvRouter, coerce_params


class CountingAodv(AodvRouter):
    def handle(self, now, event):
        self.stats["plugin_events"] = self.stats.get("plugin_events", 0) + 1
        return super().handle(now, event)


def make_router(address, params=None):
    return CountingAodv(address, coerce_params(params))


def build_line(n_nodes, area, duration_s, rng, spacing_m=200.0):
    """Nodes at x = 0, spacing_m, 2 spacing_m, ... on the area's lower edge (metres)."""
    x = np.arange(n_nodes) * spacing_m
    return StaticMobility(np.column_stack([x, np.zeros(n_nodes)]), duration_s)
'''

ENTRY_POINTS = """
[ugvnet.protocols]
myproto = ugvnet_demo_plugin:make_router

[ugvnet.mobility]
mymodel = ugvnet_demo_plugin:build_line
"""


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory) -> dict[str, str]:
    site = tmp_path_factory.mktemp("site")
    (site / "ugvnet_demo_plugin").mkdir()
    (site / "ugvnet_demo_plugin" / "__init__.py").write_text(textwrap.dedent(PLUGIN))
    info = site / "ugvnet_demo_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: ugvnet-demo-plugin\nVersion: 0.1\n"
    )
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(SRC), env.get("PYTHONPATH", "")])
    return env


def ugvnet(env: dict[str, str], *args: str, cwd: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", "from ugvnet.cli.app import main; main()", *args]
    return subprocess.run(
        cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=300, check=False
    )


def test_simulate_runs_the_plugin_protocol_on_the_plugin_mobility(plugin_env, tmp_path):
    res = ugvnet(
        plugin_env,
        "simulate",
        *("--protocol", "myproto", "--mobility", "mymodel", "--nodes", "4"),
        *("--flow", "0:3", "--duration", "5", "--json"),
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    m = json.loads(res.stdout)
    assert (m["protocol"], m["mobility"]) == ("myproto", "mymodel")
    # The subclass ran (its own counter) and routed over the line: 0 -> 1 -> 2 -> 3.
    assert m["router"]["plugin_events"] > 0
    assert m["pdr"] == 1.0 and m["hops_max"] == 3


def test_cli_help_and_errors_list_the_plugin(plugin_env, tmp_path):
    res = ugvnet(plugin_env, "simulate", "--help", cwd=tmp_path)
    assert res.returncode == 0 and "myproto" in res.stdout and "mymodel" in res.stdout
    res = ugvnet(plugin_env, "simulate", "--protocol", "nosuch", cwd=tmp_path)
    assert res.returncode == 2
    assert "myproto" in res.stderr and "Traceback" not in res.stderr


CAMPAIGN = """
name = "plugin"
nodes = 4
duration_s = 5.0
[channel]
model = "unit-disk"
[mobility]
model = "mymodel"
[sweep]
"protocol.name" = ["myproto", "aodv"]
distributions = 1
pairs = 2
"""


@pytest.mark.parametrize("backend", [["--jobs", "2"], ["--dask", "local:2"]], ids=["jobs", "dask"])
def test_campaign_workers_load_the_plugin(plugin_env, tmp_path, backend):
    if backend[0] == "--dask":
        pytest.importorskip("dask.distributed", reason="Dask is not installed")
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    res = ugvnet(
        plugin_env,
        "campaign",
        "run",
        "c.toml",
        "--out",
        "out",
        "--no-report",
        *backend,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "deprecated" not in res.stderr  # README shows the current schema
    with ResultStore.open_existing(tmp_path / "out") as store:
        records = store.records()
    assert len(records) == 4 and all(r.status == "ok" for r in records)
    by_protocol = {p: [r for r in records if r.protocol == p] for p in ("myproto", "aodv")}
    assert all(r.metrics["router"]["plugin_events"] > 0 for r in by_protocol["myproto"])
    assert all("plugin_events" not in r.metrics["router"] for r in by_protocol["aodv"])
    # Same motion, seeds and routing logic: the subclass only counts, so metrics agree.
    for mine, ref in zip(by_protocol["myproto"], by_protocol["aodv"], strict=True):
        assert mine.metrics["pdr"] == ref.metrics["pdr"]
        assert mine.metrics["control_packets"] == ref.metrics["control_packets"]
