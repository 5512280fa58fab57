"""A campaign run function that reports what the routers of the run were built with.

It runs the default pipeline (:func:`ugvnet.experiments.netsim_run.simulation_config` and
``build_run_mobility``, then :func:`ugvnet.netsim.simulation.simulate`) and adds to the
metrics what the routers themselves hold, read from the run's result
(:attr:`RunResult.routers`): the range and k_sigma of their link-lifetime predictions and
the predictions they made. Used as ``simulator = "router_probe:run"``.
"""

from __future__ import annotations

from typing import Any

from ugvnet.experiments import netsim_run


def run(spec: Any) -> dict[str, Any]:
    from ugvnet.netsim.simulation import simulate

    config = netsim_run.simulation_config(spec)
    result = simulate(config, mobility=netsim_run.build_run_mobility(spec))
    metrics = dict(result.metrics)
    params = [r.params for r in result.routers]
    lifetimes = [life for r in result.routers for (_t, _nbr, life) in r.predictions]
    metrics["probe"] = {
        "range_m": sorted({p.range_m for p in params}),
        "k_sigma": sorted({p.k_sigma for p in params}),
        "lifetimes_s": lifetimes,
    }
    return metrics
