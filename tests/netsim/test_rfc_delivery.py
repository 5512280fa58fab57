"""End-to-end AODV delivery on static topologies with the D flag and Hellos (issue 13).

With ``destination_only`` every RREP comes from the destination, and its neighbour already
holds a Hello route to it with the same sequence number and hop count. RFC 3561 §6.7
forwards an RREP only for a route created or updated; the router must still pass on the
RREP that confirms the route it holds, or no discovery completes (0 of 76 delivered before
the fix). Driven through the simulator's public API only.
"""

from __future__ import annotations

import numpy as np
import pytest

from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate

SPACING_M = 200.0  # below the 250 m default range, so only grid/chain neighbours hear each other


def _run(positions: np.ndarray, src: int, dst: int, params: dict) -> dict:
    duration = 20.0
    cfg = config_from_dict(
        {
            "nodes": len(positions),
            "duration_s": duration,
            "traffic": {"flows": [{"src": src, "dst": dst}]},
            "protocol": {"name": "aodv", "params": params},
        }
    )
    return simulate(cfg, mobility=StaticMobility(positions, duration)).metrics


CHAIN5 = np.column_stack([np.arange(5) * SPACING_M, np.zeros(5)])
GRID4 = np.array([(SPACING_M * (i % 4), SPACING_M * (i // 4)) for i in range(16)], dtype=float)


@pytest.mark.parametrize(
    ("positions", "src", "dst", "hops"),
    [(CHAIN5, 0, 4, 4), (GRID4, 0, 15, 6)],
    ids=["chain5", "grid4x4"],
)
@pytest.mark.parametrize("hello_mode", ["all", "active-routes"])
def test_d_flag_with_hellos_delivers(positions, src, dst, hops, hello_mode) -> None:
    m = _run(positions, src, dst, {"destination_only": True, "hello_mode": hello_mode})
    assert m["sent"] == 76
    assert m["pdr"] >= 0.99
    assert set(m["hops_histogram"]) == {str(hops)}  # shortest paths only (BFS distance)
