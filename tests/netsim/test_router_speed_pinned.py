"""The routers' per-reception speed work changed no result.

The digests below were recorded from commit 6b4ad6e (branch ``perf`` at its start, before
the decode-once and Hello fast-path changes) with exactly the runs built here: sha256 over
the run's metrics (JSON, sorted keys, machine timings removed) followed by the pcap bytes,
first 16 hex digits. The runs are mobile (Random Waypoint at 20 m/s) so routes break and
are repaired, for every protocol under the ``ideal`` and the ``dcf`` MAC.
"""

import pytest

from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate

from .pinning import pinned_digest

RECORDED_BEFORE_SPEEDUP = {
    ("aodv", "ideal"): "7eb3e8acfb959b2e",
    ("aodv", "dcf"): "554ea952ee599aa1",
    ("locpred", "ideal"): "bdb65a401f9a4c99",
    ("locpred", "dcf"): "da351f54ff095abb",
    ("locpred-let", "ideal"): "b4ba012a2eb4cba5",
    ("locpred-let", "dcf"): "753aa7553e7f8df4",
}


def run_digest(protocol: str, mac: str, tmp_path) -> str:
    pcap = tmp_path / "run.pcap"
    cfg = config_from_dict(
        {
            "nodes": 30,
            "duration_s": 20.0,
            "seed": 5,
            "area": {"width_m": 1000.0, "height_m": 800.0},
            "protocol": {"name": protocol},
            "mobility": {"model": "rwp", "params": {"speed_mps": 20.0}},
            "link": {"mac": mac},
            "traffic": {"pairs": 3},
            "outputs": {"pcap": str(pcap)},
        }
    )
    return pinned_digest(simulate(cfg).metrics, pcap)


@pytest.mark.parametrize("case", sorted(RECORDED_BEFORE_SPEEDUP))
def test_metrics_and_pcap_match_the_code_before_the_speedup(case, tmp_path) -> None:
    protocol, mac = case
    assert run_digest(protocol, mac, tmp_path) == RECORDED_BEFORE_SPEEDUP[case]
