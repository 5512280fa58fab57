"""``link.dcf.queue_lifetime_s``: ns-3's WifiMacQueue MaxDelay. A frame not yet
transmitted that has waited longer than the lifetime since it was queued is discarded when
the MAC wins channel access for it, with every expired frame queued behind it; the first
fresh one goes in the same access; a frame that has been on the air once runs to the retry
limit (ns-3 never expires in-flight MPDUs); with ``queue_expiry_feedback`` a discarded
unicast reaches the router as a link failure (ns-3 3.44's AODV ignores the drop reason)."""

import pytest
from tests.netsim.dcfharness import DIFS, SLOT, Harness, data_air

from ugvnet.errors import InputError
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.node import QUEUE_EXPIRED
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.base import BROADCAST

PAIR = [[0, 0], [100, 0]]
LIFETIME = 1e-3  # shorter than one 100-byte broadcast at 1 Mb/s plus its post-backoff
BCAST_AIR = data_air(100 + 28, 1e6)  # 1.4 ms


def _harness(**dcf) -> Harness:
    return Harness(PAIR, link={"dcf": {"queue_lifetime_s": LIFETIME, **dcf}})


def test_frames_queued_behind_a_long_one_expire_at_the_next_access() -> None:
    h = _harness()
    first = h.send_at(0.0, 0, BROADCAST, 100)
    second = h.send_at(0.0, 0, BROADCAST, 100)
    third = h.send_at(0.0, 0, BROADCAST, 100)
    h.run(0.1)
    # the first goes at once; the others were queued at 0 and the access after the first
    # frame (its end + DIFS + post-backoff) is past 1 ms: both discarded, neither sent
    (only,) = h.frames(0)
    assert only.t_start == 0.0 and only.t_end == pytest.approx(BCAST_AIR)
    (post,) = h.backoff_draws([31])
    access = BCAST_AIR + DIFS + post * SLOT
    assert [f for _, f in h.sinks[0].expired] == [second, third]
    assert [t for t, _ in h.sinks[0].expired] == [pytest.approx(access)] * 2
    assert first.attempts == 0 and h.mac.stats()["frames_expired"] == 2
    assert h.metrics.control_tx == 1  # the discarded frames were never transmitted


def test_the_first_fresh_frame_behind_expired_ones_goes_in_the_same_access() -> None:
    h = _harness()
    h.send_at(0.0, 0, BROADCAST, 100)
    stale = h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(1.2e-3, 0, BROADCAST, 100)  # queued 1.2 ms: fresh until 2.2 ms
    h.run(0.1)
    first, second = h.frames(0)
    ((t_expired, expired),) = h.sinks[0].expired
    assert expired is stale and h.metrics.control_tx == 2
    assert second.t_start == t_expired  # no new backoff: sent at the access it won
    assert t_expired < 1.2e-3 + LIFETIME
    assert first.t_end < t_expired


def test_retransmissions_are_never_cut_short() -> None:
    # 1 is out of range: seven attempts of at least 1.5 ms each, far beyond the lifetime
    h = Harness([[0, 0], [1000, 0]], link={"dcf": {"queue_lifetime_s": LIFETIME}})
    frame = h.send_at(0.0, 0, 1)
    h.run(1.0)
    assert len(h.frames(0, "DATA")) == 7
    assert [f for _, f in h.sinks[0].failed] == [frame]  # one link failure, at the limit
    assert h.sinks[0].expired == []


@pytest.mark.parametrize("feedback", [False, True])
def test_an_expired_unicast_is_a_link_failure_only_with_feedback(feedback: bool) -> None:
    h = _harness(queue_expiry_feedback=feedback)
    h.send_at(0.0, 0, BROADCAST, 100)
    unicast = h.send_at(0.0, 0, 1)
    h.run(0.1)
    assert len(h.frames(0)) == 1  # only the broadcast went on the air
    sink = h.sinks[0]
    assert [f for _, f in (sink.failed if feedback else sink.expired)] == [unicast]
    assert (sink.expired if feedback else sink.failed) == []


def test_no_lifetime_no_expiry() -> None:
    h = Harness(PAIR)
    for _ in range(3):
        h.send_at(0.0, 0, BROADCAST, 100)
    h.run(0.1)
    assert len(h.frames(0)) == 3 and h.sinks[0].expired == []
    assert "frames_expired" not in h.mac.stats()


def _run(dcf: dict) -> dict:
    config = config_from_dict(
        {
            "nodes": 40,
            "duration_s": 20.0,
            "seed": 3,
            "link": {"mac": "dcf", "dcf": dcf},
            "protocol": {"name": "aodv", "params": {"hello_mode": "all"}},
            "traffic": {"pairs": 4, "rate_pps": 40.0},
        }
    )
    return simulate(config).metrics


def test_in_a_run_expired_data_is_counted_and_feedback_reaches_the_router() -> None:
    # a 2 ms lifetime against 40 packets/s per flow and every node's Hellos: frames expire
    plain, counted, fed_back = (
        _run({}),
        _run({"queue_lifetime_s": 2e-3}),
        _run({"queue_lifetime_s": 2e-3, "queue_expiry_feedback": True}),
    )
    assert QUEUE_EXPIRED not in plain["drops"] and "frames_expired" not in plain["link"]
    assert counted["link"]["frames_expired"] > 0
    assert 0 < counted["drops"][QUEUE_EXPIRED] <= counted["link"]["frames_expired"]
    # with feedback the router gets the expired unicasts as link failures and drops the
    # data itself (not as queue_expired)
    assert fed_back["drops"].get(QUEUE_EXPIRED, 0) == 0
    assert fed_back["link"]["frames_expired"] > 0
    assert fed_back["router"]["link_failures"] > counted["router"]["link_failures"]


def test_feedback_needs_a_lifetime_and_the_lifetime_is_positive() -> None:
    with pytest.raises(InputError, match="queue_expiry_feedback"):
        config_from_dict({"link": {"mac": "dcf", "dcf": {"queue_expiry_feedback": True}}})
    for bad in (0, -1.0):
        with pytest.raises(InputError, match="queue_lifetime_s"):
            config_from_dict({"link": {"mac": "dcf", "dcf": {"queue_lifetime_s": bad}}})
