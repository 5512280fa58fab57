"""The campaign's default run function: one :func:`ugvnet.netsim.simulation.simulate` run.

A :class:`~ugvnet.experiments.expand.RunSpec` becomes a
:class:`~ugvnet.netsim.config.SimulationConfig` plus a prebuilt mobility:

* the mobility is built from the run's *mobility* seed (one per network size and spatial
  distribution), so every protocol and every (s, d) pair of a distribution moves on the same
  trace; pinned nodes (paper mode) are held at their positions with
  :class:`~ugvnet.mobility.static.PinnedMobility`;
* the simulator's own seed is the run's *simulation* seed (fading, jitter, services), which
  is the same for every protocol of a cell (paired comparison);
* one CBR flow from ``source`` to ``destination``.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def required_services(protocol: str) -> list[dict[str, Any]]:
    """Node services the protocol's factory declares (``required_services``: name ->
    default params); e.g. ``locpred-let`` ranks links by EKF-predicted lifetimes, which come
    from the on-board localization service."""
    from ugvnet.routing import registry

    declared = getattr(registry.get(protocol), "required_services", {}) or {}
    return [{"name": name, "params": dict(params)} for name, params in declared.items()]


def mobility_params(spec: Any) -> dict[str, Any]:
    """The mobility model's own parameters for the campaign's generic speed and pause, as
    the model's registration maps them (:func:`ugvnet.mobility.registry.campaign_params`)."""
    from ugvnet.mobility import registry

    mob = spec.mobility
    return registry.campaign_params(mob.model, mob.speed_mps, mob.pause_s)


def simulation_config(spec: Any):
    """The :class:`SimulationConfig` of one run (mobility is passed separately)."""
    from ugvnet.netsim.config import SimulationConfig, config_from_dict

    channel: dict[str, Any] = {"model": spec.network.channel, "range_m": spec.network.range_m}
    if spec.network.rician_k is not None:
        channel["k_factor"] = spec.network.rician_k
    data = {
        "nodes": spec.n_nodes,
        "area": {"width_m": spec.network.area_m[0], "height_m": spec.network.area_m[1]},
        "duration_s": spec.duration_s,
        "seed": spec.seeds.simulation,
        "mobility": {"model": spec.mobility.model, "params": mobility_params(spec)},
        "channel": channel,
        "link": {"collisions": spec.network.collisions, "mac": spec.network.mac},
        "traffic": {
            "flows": [{"src": spec.source, "dst": spec.destination}],
            "pairs": 0,
            "rate_pps": spec.traffic.rate_pps,
            "size_bytes": spec.traffic.packet_bytes,
            "start_s": spec.traffic.start_s,
            "stop_s": spec.traffic.stop_s,
        },
        "protocol": {"name": spec.protocol},
        "services": required_services(spec.protocol),
        "outputs": {"record_paths": False},
    }
    config: SimulationConfig = config_from_dict(data)
    return config


def build_run_mobility(spec: Any, config: Any):
    """The run's motion from its mobility seed, with pinned nodes held in place."""
    from ugvnet.mobility import registry
    from ugvnet.mobility.static import PinnedMobility

    area = (0.0, spec.network.area_m[0], 0.0, spec.network.area_m[1])
    rng = np.random.default_rng(spec.seeds.mobility)
    mobility = registry.build(
        spec.mobility.model, spec.n_nodes, area, spec.duration_s, rng, **mobility_params(spec)
    )
    if spec.pinned:
        mobility = PinnedMobility(mobility, {p.node: (p.x_m, p.y_m) for p in spec.pinned})
    return mobility


def run(spec: Any) -> dict[str, Any]:
    """Metrics of one network simulation (see :mod:`ugvnet.netsim.metrics`)."""
    from ugvnet.netsim.simulation import simulate

    config = simulation_config(spec)
    result = simulate(config, mobility=build_run_mobility(spec, config))
    return dict(result.metrics)
