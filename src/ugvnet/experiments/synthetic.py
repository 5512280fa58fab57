"""A synthetic run function: deterministic pseudo-metrics from a run's configuration.

It exercises the campaign machinery (expansion, store, backends, resume, figures, report)
without the network simulator, e.g. ``simulator = "ugvnet.experiments.synthetic:run"`` in a
campaign file. Its numbers mean nothing about routing; they only follow the same shape as
the simulator's metrics. Like every run function it is pure: same RunSpec, same metrics.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

#: Optional artificial slowness per run, seconds (tests of interruption); it never changes
#: a result.
DELAY_ENV = "UGVNET_SYNTHETIC_DELAY_S"

_PROTOCOL_GAIN = {"aodv": 0.0, "locpred": 0.08, "locpred-let": 0.1}


def run(spec: Any) -> dict[str, Any]:
    """Metrics of one synthetic run: PDR falls with distance-like noise, LocPred gains a bit."""
    delay = float(os.environ.get(DELAY_ENV, "0") or 0)
    if delay > 0:
        time.sleep(delay)
    rng = np.random.default_rng([spec.seeds.simulation, spec.seeds.mobility])
    reach = float(np.clip(0.6 + 0.003 * spec.n_nodes + 0.1 * rng.standard_normal(), 0.05, 1.0))
    base = float(np.clip(reach * rng.uniform(0.3, 0.7), 0.0, 1.0))
    pdr = float(np.clip(base * (1.0 + _PROTOCOL_GAIN.get(spec.protocol, 0.0)), 0.0, reach))
    traffic = spec.config.traffic
    sent = int(traffic.rate_pps * (spec.duration_s - traffic.start_s))
    received = round(pdr * sent)
    hops = 1.0 + spec.n_nodes / 40.0 + rng.uniform(0, 2)
    delay_ms = hops * 2.0 * (1.05 if spec.protocol != "aodv" else 1.0)
    return {
        "pdr": received / sent if sent else 0.0,
        "sent": sent,
        "received": received,
        "delay_ms_mean": delay_ms + 30.0,
        "delay_ms_mean_excl_discovery": delay_ms if received else float("nan"),
        "reachable_frac": reach,
        "control_packets": int(50 * spec.n_nodes * rng.uniform(0.5, 1.5)),
        "route_discoveries": int(rng.integers(1, 10)),
        "drops": {"no_route": sent - received, "queue": 0},
        "wall_s": 0.0,
    }
