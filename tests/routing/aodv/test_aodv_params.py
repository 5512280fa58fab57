"""AODV parameters: RFC 3561 §10 defaults and formulas, independently recomputed in ms."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from ugvnet.config_io import build_model
from ugvnet.errors import InputError
from ugvnet.routing.aodv.params import AodvParams


def test_derived_values_match_rfc_section_10_in_milliseconds() -> None:
    p = AodvParams()
    # RFC 3561 §10 table, computed by hand from the defaults (ms)
    assert p.net_traversal_time_s * 1000 == pytest.approx(2 * 40 * 35)  # 2800
    assert p.path_discovery_time_s * 1000 == pytest.approx(2 * 2800)
    # MY_ROUTE_TIMEOUT: the table's 2 * ACTIVE_ROUTE_TIMEOUT (6 s) is below the MUST of
    # 2 * PATH_DISCOVERY_TIME, which wins
    assert p.my_route_timeout_s * 1000 == pytest.approx(max(2 * 3000, 2 * 5600))
    assert p.next_hop_wait_s * 1000 == pytest.approx(40 + 10)
    assert p.delete_period_s * 1000 == pytest.approx(5 * max(3000, 1000))
    assert p.ring_traversal_time_s(1) * 1000 == pytest.approx(2 * 40 * (1 + 2))
    assert p.hello_lifetime_s * 1000 == pytest.approx(2 * 1000)
    assert p.max_repair_ttl == 10
    # expanding-ring BLACKLIST_TIMEOUT: ((7 - 1) // 2 + 1 + 2) * 2800
    assert p.blacklist_timeout_s * 1000 == pytest.approx(6 * 2800)
    every = AodvParams(hello_mode="all")  # TTL_START 2: ((7 - 2) // 2 + 1 + 2) * 2800
    assert every.blacklist_timeout_s * 1000 == pytest.approx(5 * 2800)
    assert AodvParams(ttl_start=35, ttl_threshold=35).blacklist_timeout_s == pytest.approx(2 * 2.8)


def test_ring_sequence_and_waits() -> None:
    p = AodvParams()
    assert p.ring_ttls() == [1, 3, 5, 7, 35, 35, 35]
    waits_ms = [w * 1000 for w in p.rreq_waits_s()]
    assert waits_ms == pytest.approx([240, 400, 560, 720, 2800, 5600, 11200])
    hello = AodvParams(hello_mode="all")  # TTL_START 2 (§10 note)
    assert hello.ring_ttls() == [2, 4, 6, 35, 35, 35]
    assert [w * 1000 for w in hello.rreq_waits_s()] == pytest.approx(
        [2 * 40 * (t + 2) for t in (2, 4, 6)] + [2800, 5600, 11200]
    )
    # after a lost route of 4 hops: 4 + TTL_INCREMENT, then past TTL_THRESHOLD: NET_DIAMETER
    assert hello.ring_ttls(4) == [6, 35, 35, 35]


def test_params_are_frozen_and_validated_with_input_errors() -> None:
    p = AodvParams()
    with pytest.raises(ValidationError):
        p.net_diameter = 10  # type: ignore[misc]
    with pytest.raises(InputError, match="protocol.params.hello_mode"):
        build_model(AodvParams, {"hello_mode": "sometimes"}, "protocol.params")
    with pytest.raises(InputError, match="active_route_timeout_s"):
        build_model(AodvParams, {"active_route_timeout_s": 2.0}, "protocol.params")
    with pytest.raises(InputError, match="unknown key"):
        build_model(AodvParams, {"no_such": 1}, "protocol.params")
