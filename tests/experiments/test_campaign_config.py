import tomllib

import pytest

from ugvnet.errors import InputError
from ugvnet.experiments.config import (
    CampaignConfig,
    build_campaign,
    load_campaign,
    preset_names,
    preset_text,
)


def test_presets_are_valid_and_paper_matches_section_5_2_1() -> None:
    assert {"paper", "paper-literal", "quick"} <= set(preset_names())
    paper = load_campaign("paper")
    assert paper.sweep.n_nodes == [50, 75, 100, 125]
    assert (paper.sweep.distributions, paper.sweep.pairs) == (5, 10)
    assert paper.network.area_m == (2000.0, 1500.0)
    assert paper.network.range_m == 250.0
    assert paper.network.channel == "rician"
    assert paper.mobility.speed_mps == 45.0
    assert (paper.traffic.rate_pps, paper.traffic.packet_bytes) == (4.0, 512)
    assert paper.protocols == ["aodv", "locpred", "locpred-let"]
    assert paper.mode == "paired"
    assert load_campaign("paper-literal").mode == "paper"


def test_quick_preset_is_the_same_pipeline_but_smaller() -> None:
    quick, paper = load_campaign("quick"), load_campaign("paper")
    size = lambda c: len(c.sweep.n_nodes) * c.sweep.distributions * c.sweep.pairs  # noqa: E731
    assert size(quick) < size(paper) and quick.duration_s < paper.duration_s
    assert quick.protocols == paper.protocols and quick.network == paper.network


def test_preset_text_round_trips_to_the_same_model() -> None:
    for name in preset_names():
        assert build_campaign(tomllib.loads(preset_text(name))) == load_campaign(name)


def test_defaults_equal_the_paper_preset_apart_from_name() -> None:
    paper = load_campaign("paper")
    assert CampaignConfig(name="paper") == paper


@pytest.mark.parametrize(
    ("data", "field", "hint"),
    [
        ({"nodes": 5}, "nodes", "known key"),
        ({"sweep": {"n_nodez": [5]}}, "sweep.n_nodez", "known key"),
        ({"duration_s": "long"}, "duration_s", "number"),
        ({"sweep": {"n_nodes": [0]}}, "sweep.n_nodes.0", "a number >= 2"),
        ({"duration_s": -1.0}, "duration_s", "a number > 0"),
        ({"protocols": ["aodv", "dsr"]}, "protocols.1", "locpred"),
        ({"mode": "fair"}, "mode", "paired"),
        ({"network": {"range_m": 0}}, "network.range_m", "a number > 0"),
        ({"duration_s": 1.0, "traffic": {"start_s": 2.0}}, "campaign", "start_s"),
    ],
)
def test_invalid_values_name_the_key_and_what_is_allowed(data, field, hint) -> None:
    with pytest.raises(InputError) as info:
        build_campaign(data)
    assert info.value.field == field
    assert hint in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_preset_lists_presets() -> None:
    with pytest.raises(InputError, match="quick"):
        load_campaign("no-such-preset")
