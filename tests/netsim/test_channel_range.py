"""LocPred's link-lifetime prediction runs with the channel's range (issue 15 item 3)."""

from __future__ import annotations

import pytest

from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate, with_channel_range
from ugvnet.routing import registry
from ugvnet.routing.locpred import LocPredLetParams

BASE = {"nodes": 4, "duration_s": 3.0, "traffic": {"pairs": 1}}


@pytest.mark.parametrize("protocol", ["locpred", "locpred-let"])
def test_the_routers_predict_with_the_configured_radio_range(protocol) -> None:
    cfg = config_from_dict(
        {**BASE, "protocol": {"name": protocol}, "channel": {"model": "unit-disk", "range_m": 400}}
    )
    result = simulate(cfg)
    assert {r.params.range_m for r in result.routers} == {400.0}


def test_an_explicit_protocol_range_is_kept() -> None:
    cfg = config_from_dict(
        {
            **BASE,
            "protocol": {"name": "locpred-let", "params": {"range_m": 300, "k_sigma": 0.5}},
            "channel": {"range_m": 400},
        }
    )
    result = simulate(cfg)
    assert {(r.params.range_m, r.params.k_sigma) for r in result.routers} == {(300.0, 0.5)}


def test_only_protocols_with_a_range_parameter_get_one() -> None:
    assert with_channel_range(registry.get("aodv"), None, 400.0) is None
    let = registry.get("locpred-let")
    assert with_channel_range(let, {"k_sigma": 1.0}, 400.0) == {"k_sigma": 1.0, "range_m": 400.0}
    given = LocPredLetParams(range_m=200.0)
    assert with_channel_range(let, given, 400.0) is given


def test_the_cli_range_reaches_locpred_let() -> None:
    from ugvnet.cli.simulate import build_config_dict

    data = build_config_dict({}, protocol="locpred-let", range_m=400.0, nodes=4, duration=3.0)
    result = simulate(config_from_dict(data))
    assert result.routers[0].params.range_m == 400.0
