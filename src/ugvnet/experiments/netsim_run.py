"""The campaign's default run function: one :func:`ugvnet.netsim.simulation.simulate` run.

A :class:`~ugvnet.experiments.expand.RunSpec` carries its whole
:class:`~ugvnet.netsim.config.SimulationConfig`; this module adds the prebuilt mobility:

* the mobility is built from the run's *mobility* seed (one per network size and spatial
  distribution), so every protocol and every (s, d) pair of a distribution moves on the same
  trace; pinned nodes (paper mode) are held at their positions with
  :class:`~ugvnet.mobility.static.PinnedMobility`;
* the simulator's own seed is the run's *simulation* seed (fading, jitter, services), which
  is the same for every protocol of a cell (paired comparison);
* one CBR flow from ``source`` to ``destination`` (set by the expansion).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def simulation_config(spec: Any):
    """The :class:`SimulationConfig` of one run (mobility is passed separately): the run
    carries it whole (:attr:`RunSpec.config <ugvnet.experiments.expand.RunSpec>`)."""
    from ugvnet.netsim.config import SimulationConfig

    config: SimulationConfig = spec.config
    return config


def build_run_mobility(spec: Any, config: Any = None):
    """The run's motion from its mobility seed, with pinned nodes held in place
    (``config``: the run's configuration, default ``spec.config``)."""
    from ugvnet.mobility import registry
    from ugvnet.mobility.static import PinnedMobility

    config = spec.config if config is None else config
    area = (0.0, config.area.width_m, 0.0, config.area.height_m)
    rng = np.random.default_rng(spec.seeds.mobility)
    mobility = registry.build(
        config.mobility.model, config.nodes, area, config.duration_s, rng, **config.mobility.params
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
