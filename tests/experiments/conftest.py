"""Tiny campaigns on the synthetic run function (the real simulator is tested elsewhere)."""

from __future__ import annotations

import pytest

from ugvnet.experiments.config import CampaignConfig, build_campaign

SYNTHETIC = "ugvnet.experiments.synthetic:run"


def _tiny_campaign(**overrides) -> CampaignConfig:
    data = {
        "name": "tiny",
        "seed": 7,
        "duration_s": 20.0,
        "simulator": SYNTHETIC,
        "sweep": {
            "nodes": [10, 20],
            "protocol.name": ["aodv", "locpred", "locpred-let"],
            "distributions": 2,
            "pairs": 3,
        },
    }
    data.update(overrides)
    return build_campaign(data)


@pytest.fixture
def tiny_campaign():
    """Factory: a tiny synthetic campaign with keys overridden."""
    return _tiny_campaign


@pytest.fixture
def campaign() -> CampaignConfig:
    return _tiny_campaign()
