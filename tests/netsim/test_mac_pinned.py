"""The ``ideal`` and ``csma`` MACs behind the MAC registry reproduce the link layer they
were split out of, byte for byte.

The digests below were recorded from commit 9af7ed3 (branch ``rfc``: the monolithic
``netsim/link.py`` ``Medium``, before the MAC/PHY split, with the RFC 3561 routing fixes)
with exactly the runs built here: sha256 over the run's metrics (JSON, sorted keys, machine
timings removed) followed by the pcap bytes, first 16 hex digits. The split was first
pinned the same way against 3dc585a (before the routing fixes), and both pins held.
"""

import pytest

from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate

from .pinning import pinned_digest

RECORDED_BEFORE_SPLIT = {
    "default": ({}, "unit-disk", "952373baa45fc27a"),
    "collisions": ({"collisions": True}, "unit-disk", "3788e3104b31c0a2"),
    "rician-collisions": ({"collisions": True}, "rician", "41c8ab669585712f"),
    "csma": ({"collisions": True, "mac": "csma"}, "unit-disk", "630cec9927434b1e"),
    "csma-rician": ({"mac": "csma"}, "rician", "7de7aa5db7132f24"),
}


def run_digest(link: dict, channel: str, tmp_path) -> str:
    pcap = tmp_path / "run.pcap"
    cfg = config_from_dict(
        {
            "nodes": 30,
            "duration_s": 20.0,
            "seed": 3,
            "area": {"width_m": 1000.0, "height_m": 800.0},
            "channel": {"model": channel},
            "link": link,
            "traffic": {"pairs": 3},
            "outputs": {"pcap": str(pcap)},
        }
    )
    return pinned_digest(simulate(cfg).metrics, pcap)


@pytest.mark.parametrize("case", sorted(RECORDED_BEFORE_SPLIT))
def test_metrics_and_pcap_match_the_pre_split_link_layer(case: str, tmp_path) -> None:
    link, channel, digest = RECORDED_BEFORE_SPLIT[case]
    assert run_digest(link, channel, tmp_path) == digest


def test_none_is_a_deprecated_alias_of_ideal(tmp_path) -> None:
    assert run_digest({"mac": "none"}, "unit-disk", tmp_path) == RECORDED_BEFORE_SPLIT["default"][2]
    cfg = config_from_dict({"link": {"mac": "none"}})
    assert cfg.link.mac == "ideal"
