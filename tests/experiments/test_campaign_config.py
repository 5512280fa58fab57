import tomllib

import pytest

from ugvnet.errors import DeprecatedKeyWarning, InputError
from ugvnet.experiments.config import (
    CampaignConfig,
    build_campaign,
    load_campaign,
    preset_names,
    preset_text,
)
from ugvnet.netsim.config import SimulationConfig


def test_presets_are_valid_and_paper_matches_section_5_2_1() -> None:
    assert {"paper", "paper-literal", "quick"} <= set(preset_names())
    paper = load_campaign("paper")
    assert paper.sizes == [50, 75, 100, 125]
    assert (paper.sweep.distributions, paper.sweep.pairs) == (5, 10)
    base = paper.base
    assert (base.area.width_m, base.area.height_m) == (2000.0, 1500.0)
    assert (base.channel.model, base.channel.range_m) == ("rician", 250.0)
    assert base.mobility.model == "rwp"
    assert base.mobility.params == {"speed_mps": 45.0, "pause_s": 0.0}
    assert (base.traffic.rate_pps, base.traffic.size_bytes) == (4.0, 512)
    assert paper.protocols == ["aodv", "locpred", "locpred-let"]
    assert paper.mode == "paired" and paper.seed == 2016 and paper.duration_s == 100.0
    assert load_campaign("paper-literal").mode == "paper"


def test_quick_preset_is_the_same_pipeline_but_smaller() -> None:
    quick, paper = load_campaign("quick"), load_campaign("paper")
    assert quick.run_count < paper.run_count and quick.duration_s < paper.duration_s
    assert quick.protocols == paper.protocols
    for section in ("area", "channel", "link", "mobility", "traffic", "protocol"):
        assert getattr(quick.base, section) == getattr(paper.base, section)


def test_preset_text_round_trips_to_the_same_model() -> None:
    for name in preset_names():
        assert build_campaign(tomllib.loads(preset_text(name))) == load_campaign(name)


def test_campaign_defaults_are_the_simulate_defaults() -> None:
    # One schema: a campaign's base is a SimulationConfig with the same defaults.
    assert CampaignConfig().base == SimulationConfig()
    assert build_campaign({"name": "x"}).base.channel.model == "unit-disk"


def test_an_old_style_file_keeps_the_old_campaign_defaults() -> None:
    # Before the one schema, a campaign file with only a name and a protocol list was the
    # paper's campaign (Rician, seed 2016, 100 s, N = 50..125, 45 m/s).
    with pytest.warns(DeprecatedKeyWarning) as notes:
        old = build_campaign({"name": "paper", "protocols": ["aodv", "locpred", "locpred-let"]})
    assert old == load_campaign("paper")
    texts = [str(n.message) for n in notes]
    assert any("protocols" in t and "sweep.protocol.name" in t for t in texts)
    assert any("channel.model = 'rician'" in t and "seed = 2016" in t for t in texts)


@pytest.mark.parametrize(
    ("data", "field", "hint"),
    [
        ({"nodez": 5}, "nodez", "known key"),
        ({"sweep": {"n_nodez": [5]}}, "sweep.n_nodez", "not a key of the top level"),
        ({"duration_s": "long"}, "duration_s", "number"),
        ({"sweep": {"nodes": [0]}}, "sweep.nodes", "a number >= 2"),
        ({"duration_s": -1.0}, "duration_s", "a number > 0"),
        ({"sweep": {"protocol.name": ["aodv", "dsr"]}}, "sweep.protocol.name", "locpred"),
        ({"mode": "fair"}, "mode", "paired"),
        ({"channel": {"range_m": 0}}, "channel.range_m", "a number > 0"),
        ({"duration_s": 1.0, "traffic": {"start_s": 2.0}}, "traffic.start_s", "duration_s"),
        ({"sweep": {"channel.range_m": [200, -1]}}, "sweep.channel.range_m", "a number > 0"),
        ({"sweep": {"channel.range_m": 200}}, "sweep.channel.range_m", "a non-empty list"),
        ({"sweep": {"channel.range_m": [200, 200.0]}}, "sweep.channel.range_m", "distinct"),
        ({"sweep": {"seed": [1, 2]}}, "sweep.seed", "campaign seed"),
        (
            {"sweep": {"duration_s": [5.0, 10.0], "traffic.start_s": [1.0, 7.0]}},
            "sweep",
            "go together",
        ),
        ({"traffic": {"flows": [{"src": 0, "dst": 1}]}}, "traffic.flows", "one flow per"),
        ({"sweep": {"channel": [{}], "channel.range_m": [1]}}, "sweep.channel", "contain"),
        (
            {"protocol": {"name": "locpred-let"}, "sweep": {"protocol.params.k_sigma": [1, -2]}},
            "sweep.protocol.params.k_sigma",
            "a number >= 0",
        ),
        # old keys: the error names the key as the file wrote it
        ({"protocols": ["aodv", "dsr"]}, "protocols", "locpred"),
        ({"network": {"range_m": 0}}, "network.range_m", "a number > 0"),
        ({"sweep": {"n_nodes": [0]}}, "sweep.n_nodes", "a number >= 2"),
        ({"network": {"range_m": 200}, "channel": {"range_m": 250}}, "network.range_m", "alone"),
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
