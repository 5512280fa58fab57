"""The entry-point registries (ugvnet.plugins): lazy loading, errors, run-time additions."""

from __future__ import annotations

import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

from ugvnet import plugins
from ugvnet.errors import InputError
from ugvnet.experiments.backends import ProcessPoolBackend
from ugvnet.experiments.config import build_campaign
from ugvnet.experiments.runner import check_worker_visible, run_campaign

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def _registry(points: dict[str, str], monkeypatch) -> plugins.Registry:
    group = "ugvnet.test-group"
    eps = [metadata.EntryPoint(n, v, group) for n, v in points.items()]
    monkeypatch.setattr(plugins, "entry_points", lambda g: eps if g == group else [])
    return plugins.Registry(group, "thing", "thing")


def test_builtins_are_the_entry_points_declared_in_pyproject() -> None:
    declared = tomllib.loads(PYPROJECT.read_text())["project"]["entry-points"]
    groups = (
        plugins.PROTOCOLS,
        plugins.ESTIMATORS,
        plugins.MOBILITY,
        plugins.CHANNELS,
        plugins.MAC,
    )
    for group in groups:
        assert plugins.names(group) == ", ".join(sorted(declared[group]))
    assert plugins.names(plugins.PROTOCOLS) == "aodv, locpred, locpred-let"
    assert plugins.names(plugins.MAC) == "csma, dcf, ideal"


def test_listing_imports_nothing_and_lookup_imports_the_module(monkeypatch, tmp_path) -> None:
    (tmp_path / "ugvnet_lazy_plugin.py").write_text("def make():\n    return 'made'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = _registry({"lazy": "ugvnet_lazy_plugin:make"}, monkeypatch)
    assert reg.available() == ["lazy"]
    assert "ugvnet_lazy_plugin" not in sys.modules
    assert reg.get("lazy")() == "made"
    assert "ugvnet_lazy_plugin" in sys.modules
    sys.modules.pop("ugvnet_lazy_plugin")


def test_unknown_name_is_an_input_error_listing_every_name(monkeypatch) -> None:
    reg = _registry({"b": "x:y", "a": "x:z"}, monkeypatch)
    with pytest.raises(InputError) as info:
        reg.get("c")
    assert (info.value.field, info.value.allowed) == ("thing", "one of a, b")


def test_a_name_declared_twice_with_different_targets_is_refused(monkeypatch) -> None:
    group = "ugvnet.test-group"
    eps = [metadata.EntryPoint("a", "m:one", group), metadata.EntryPoint("a", "m:two", group)]
    monkeypatch.setattr(plugins, "entry_points", lambda g: eps)
    with pytest.raises(RuntimeError, match="declared twice"):
        plugins.Registry(group, "thing").available()


def test_runtime_registration_is_local_and_cannot_shadow_an_entry_point(monkeypatch) -> None:
    reg = _registry({"a": "x:y"}, monkeypatch)
    with pytest.raises(ValueError, match="already provided"):
        reg.register("a", object())
    reg.register("local", "obj")
    assert reg.available() == ["a", "local"] and reg.is_runtime("local")
    assert not reg.is_runtime("a")
    reg.unregister("local")
    assert reg.available() == ["a"]


def test_an_error_inside_a_plugin_module_propagates(monkeypatch, tmp_path) -> None:
    (tmp_path / "ugvnet_broken_plugin.py").write_text("import ugvnet_no_such_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = _registry({"broken": "ugvnet_broken_plugin:make"}, monkeypatch)
    with pytest.raises(ModuleNotFoundError, match="ugvnet_no_such_dependency_xyz"):
        reg.get("broken")


def test_campaign_names_come_from_the_registry_before_any_simulator_import() -> None:
    with pytest.raises(InputError) as info:
        build_campaign({"protocols": ["aodv", "dsr"]})
    assert info.value.field == "protocols" and "locpred-let" in info.value.allowed
    with pytest.raises(InputError) as info:
        build_campaign({"mobility": {"model": "levy"}})
    assert info.value.field == "mobility.model" and "gauss-markov" in info.value.allowed


def test_a_protocol_registered_only_here_is_refused_for_worker_processes(
    monkeypatch, tmp_path
) -> None:
    from ugvnet.routing import registry
    from ugvnet.routing.aodv import make_router

    monkeypatch.setattr(registry.PROTOCOL_REGISTRY, "_runtime", {})
    registry.register("local-aodv", make_router)
    campaign = build_campaign({"nodes": 3, "protocol": {"name": "local-aodv"}})
    with pytest.raises(InputError) as info:
        check_worker_visible(campaign)
    assert info.value.field == "protocol.name" and "entry point" in info.value.allowed
    with pytest.raises(InputError):
        run_campaign(campaign, tmp_path, backend=ProcessPoolBackend(2))
    assert not (tmp_path / "results.sqlite").exists()


def test_a_protocol_registered_by_the_simulator_module_is_visible_to_workers(
    monkeypatch, tmp_path
) -> None:
    (tmp_path / "ugvnet_sim_with_protocol.py").write_text(
        "from ugvnet.routing import registry\n"
        "from ugvnet.routing.aodv import AodvRouter\n"
        "from ugvnet.experiments.netsim_run import run\n"
        "def make(address, params=None):\n"
        "    return AodvRouter(address)\n"
        "registry.register('sim-aodv', make)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from ugvnet.routing import registry

    monkeypatch.setattr(registry.PROTOCOL_REGISTRY, "_runtime", {})
    sys.modules.pop("ugvnet_sim_with_protocol", None)
    campaign = build_campaign(
        {"protocol": {"name": "sim-aodv"}, "simulator": "ugvnet_sim_with_protocol:run"}
    )
    check_worker_visible(campaign)  # no error: workers import the simulator module too
    sys.modules.pop("ugvnet_sim_with_protocol")


def test_a_registered_channel_is_built_by_the_simulator(monkeypatch) -> None:
    from ugvnet.netsim.channel import UnitDiskChannel
    from ugvnet.netsim.channel_registry import CHANNEL_REGISTRY
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import simulate

    monkeypatch.setattr(CHANNEL_REGISTRY, "_runtime", {})
    # Half the configured range: the 200 m hops of the chain below no longer connect.
    CHANNEL_REGISTRY.register("half-disk", lambda cfg: UnitDiskChannel(cfg.range_m / 2))
    base = {
        "nodes": 3,
        "duration_s": 4.0,
        "mobility": {"model": "static", "params": {"positions": [[0, 0], [200, 0], [400, 0]]}},
        "traffic": {"flows": [{"src": 0, "dst": 2}]},
    }
    full = simulate(config_from_dict({**base, "channel": {"model": "unit-disk"}}))
    half = simulate(config_from_dict({**base, "channel": {"model": "half-disk"}}))
    assert full.metrics["pdr"] == 1.0 and half.metrics["received"] == 0
    assert half.metrics["channel"] == "half-disk"
    with pytest.raises(InputError) as info:
        config_from_dict({**base, "channel": {"model": "free-space"}})
    assert (
        info.value.field == "channel.model" and "half-disk, rician, unit-disk" in info.value.allowed
    )


def test_checking_a_mac_name_imports_no_mac_nor_the_event_kernel() -> None:
    # The real-time driver reads SimulationConfig; it must not pull in the simulator
    # (pyproject's import-linter contracts). A fresh interpreter shows what is imported.
    import os
    import subprocess

    code = (
        "import sys\n"
        "from ugvnet.netsim.config import LinkConfig\n"
        "assert LinkConfig(mac='none').mac == 'ideal'\n"
        "assert LinkConfig(mac='dcf').mac == 'dcf'\n"
        "try:\n"
        "    LinkConfig(mac='tdma')\n"
        "except ValueError as e:\n"
        "    assert 'one of csma, dcf, ideal' in str(e), e\n"
        "else:\n"
        "    raise AssertionError('tdma accepted')\n"
        "print(sorted(m for m in sys.modules if m.startswith(('ugvnet.netsim.mac.', "
        "'ugvnet.netsim.kernel', 'ugvnet.netsim.phy'))))\n"
    )
    src = str(PYPROJECT.parent / "src")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"


def test_the_mac_registry_loads_the_mac_class_on_lookup() -> None:
    from ugvnet.netsim import mac_registry
    from ugvnet.netsim.mac.dcf import DcfMac
    from ugvnet.netsim.mac.ideal import IdealMac

    assert mac_registry.get("dcf") is DcfMac
    assert mac_registry.get("none") is IdealMac  # deprecated alias
    with pytest.raises(InputError) as info:
        mac_registry.get("tdma")
    assert (info.value.field, info.value.allowed) == ("link.mac", "one of csma, dcf, ideal")
