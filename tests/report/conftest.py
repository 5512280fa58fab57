import pytest

from ugvnet.experiments.config import build_campaign

SYNTHETIC = "ugvnet.experiments.synthetic:run"


@pytest.fixture
def paper_shaped_campaign():
    """The paper's four sizes, tiny otherwise, on the synthetic run function."""
    return build_campaign(
        {
            "name": "shape",
            "seed": 3,
            "duration_s": 20.0,
            "simulator": SYNTHETIC,
            "sweep": {
                "nodes": [50, 75, 100, 125],
                "protocol.name": ["aodv", "locpred", "locpred-let"],
                "distributions": 2,
                "pairs": 3,
            },
        }
    )
