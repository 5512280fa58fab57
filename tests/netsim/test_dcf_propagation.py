"""``link.dcf.propagation_delay``: every receiver sees a frame from start + d/c to end + d/c.

Expected instants are derived here from the distances and c (the harness passes
c = 3e8 m/s) and the 802.11b numbers of dcfharness, not taken from the code."""

import pytest

from ugvnet.errors import InputError
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.kernel import Kernel
from ugvnet.routing.base import BROADCAST

from .dcfharness import ACK_AIR, DIFS, SIFS, SLOT, Harness, data_air

C = 3e8
D = 150.0  # m between the two senders: in range of each other (250 m unit disk)
DELAY = D / C  # 0.5 us
IP_512 = 512 + 28
IP_100 = 100 + 28
ON = {"dcf": {"propagation_delay": True}}


def _pair_and_listener(link=None) -> Harness:
    # 0 and 1 are 150 m apart; 2 hears both, 90 m from each
    return Harness([[0, 0], [D, 0], [D / 2, 45]], link=link)


def test_two_nodes_that_start_within_d_over_c_both_transmit_and_collide() -> None:
    h = _pair_and_listener(ON)
    h.send_at(0.0, 0, 2)
    # 1 gets its frame 0.4 us later: 0's frame has not reached it yet (0.5 us), the medium
    # has been idle for longer than DIFS, so it sends at once
    h.send_at(0.8 * DELAY, 1, 2)
    h.run(0.01)
    a, b = h.frames(0, "DATA")[0], h.frames(1, "DATA")[0]
    assert a.t_start == 0.0 and b.t_start == pytest.approx(0.8 * DELAY, abs=1e-15)
    # equal powers at 2 (unit disk): SINR 0 dB, below 11 Mb/s's 10 dB: both lost, no ACK,
    # both retry
    assert not {(2, a.serial), (2, b.serial)} & set(h.decoded)
    assert (2, a.serial) in h.errored  # 2 locked onto the first to arrive
    assert h.frames(2, "ACK")[0].t_start > b.t_end  # the first ACK answers a retry
    assert h.metrics.unicast_failed_attempts >= 2


def test_a_listener_locks_onto_the_frame_that_reaches_it_first() -> None:
    # listener 2 beside 1: 1's frame (started 0.4 us later) reaches it at 0.43 us, 0's at
    # 0.50 us; at 1 Mb/s an equal-power overlap (SINR 0 dB) is above -3.4 dB: the locked
    # frame is decoded, the other one only interferes
    h = Harness([[0, 0], [D, 0], [D, 10]], link=ON)
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(0.8 * DELAY, 1, BROADCAST, 100)
    h.run(0.01)
    a, b = h.frames(0)[0], h.frames(1)[0]
    assert b.arrival(2) == pytest.approx(0.8 * DELAY + 10 / C, abs=1e-15)
    assert a.arrival(2) == pytest.approx((D**2 + 100) ** 0.5 / C, abs=1e-15)
    assert (2, b.serial) in h.decoded and (2, a.serial) not in h.decoded
    assert [f.sender for _, f in h.sinks[2].received] == [1]


def test_without_propagation_delay_the_same_pair_defers() -> None:
    h = _pair_and_listener()
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(0.8 * DELAY, 1, BROADCAST, 100)
    h.run(0.01)
    a, b = h.frames(0)[0], h.frames(1)[0]
    (k,) = h.backoff_draws([31])  # 1's backoff is the first draw (0 sent at once)
    assert b.t_start == pytest.approx(a.t_end + DIFS + k * SLOT, abs=1e-12)
    assert len(h.sinks[2].received) == 2


def test_a_node_that_gets_its_frame_after_the_first_arrived_defers() -> None:
    h = _pair_and_listener(ON)
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(2 * DELAY, 1, BROADCAST, 100)  # 0's frame reached 1 at 0.5 us: busy
    h.run(0.01)
    a, b = h.frames(0)[0], h.frames(1)[0]
    (k,) = h.backoff_draws([31])
    # 1's medium turns idle when 0's frame has left it, end + d/c; then DIFS + backoff
    assert b.t_start == pytest.approx(a.t_end + DELAY + DIFS + k * SLOT, abs=1e-12)
    assert len(h.sinks[2].received) == 2 and h.errored == []


def test_the_reception_interval_is_shifted_by_exactly_d_over_c() -> None:
    h = Harness([[0, 0], [D, 0], [0, 200]], link=ON)
    h.send_at(0.001, 0, BROADCAST, 100)
    h.run(0.01)
    (f,) = h.frames(0)
    assert f.t_end - f.t_start == pytest.approx(data_air(IP_100, 1e6), abs=1e-12)
    for node, dist in ((1, D), (2, 200.0)):
        (arrived,) = [t for r, s, t in h.arrivals if r == node and s == f.serial]
        (left,) = [t for r, s, t in h.departures if r == node and s == f.serial]
        assert arrived == pytest.approx(0.001 + dist / C, abs=1e-15)
        assert left == pytest.approx(f.t_end + dist / C, abs=1e-15)
        ((t_rx, _),) = h.sinks[node].received
        assert t_rx == pytest.approx(f.t_end + dist / C, abs=1e-15)
    # the nearer receiver first
    assert [r for r, s, _ in h.arrivals if s == f.serial] == [1, 2]


def test_a_unicast_exchange_takes_exactly_two_d_over_c_longer() -> None:
    ends = {}
    for name, link in (("off", None), ("on", ON)):
        h = Harness([[0, 0], [D, 0]], link=link)
        h.send_at(0.0, 0, 1)
        h.run(0.1)
        (data,) = h.frames(0, "DATA")
        (ack,) = h.frames(1, "ACK")
        extra = DELAY if name == "on" else 0.0
        # DATA from 0 at once; it leaves 1 d/c after its end; 1 answers SIFS later
        assert ack.t_start == pytest.approx(data_air(IP_512, 11e6) + extra + SIFS, abs=1e-12)
        # the ACK reaches 0 d/c after its own end: the exchange is over for 0 then
        assert h.sinks[0].done == pytest.approx([ack.t_end + extra], abs=1e-12)
        assert h.sinks[0].failed == [] and len(h.sinks[1].received) == 1
        ends[name] = h.sinks[0].done[0]
    exchange = data_air(IP_512, 11e6) + SIFS + ACK_AIR
    assert ends["off"] == pytest.approx(exchange, abs=1e-12)
    assert ends["on"] - ends["off"] == pytest.approx(2 * DELAY, abs=1e-12)


@pytest.mark.parametrize("round_trip, acked", [(15e-6, True), (30e-6, False)])
def test_the_acks_round_trip_must_fit_in_ack_timeouts_slot(round_trip, acked) -> None:
    # ACKTimeout = SIFS + slot + aRxPHYStartDelay (the PLCP): PHY-RXSTART (the ACK's
    # arrival + PLCP) must come within it, so the round trip 2 d/c must fit in the 20 us
    # slot; a slow medium makes 150 m take 7.5 us or 15 us each way
    h = Harness([[0, 0], [D, 0]], link=ON, propagation_speed_mps=2 * D / round_trip)
    h.send_at(0.0, 0, 1)
    h.run(1.0)
    if acked:
        assert len(h.frames(0, "DATA")) == 1 and h.sinks[0].failed == []
        assert h.sinks[0].done == pytest.approx([h.frames(1, "ACK")[0].t_end + round_trip / 2])
    else:  # every attempt times out: 7 transmissions (short retry limit), then failure
        assert len(h.frames(0, "DATA")) == 7 and len(h.sinks[0].failed) == 1
    assert len(h.sinks[1].received) == 1  # retries of a received frame are not delivered


def test_the_option_is_a_boolean_in_the_config() -> None:
    assert config_from_dict({}).link.dcf.propagation_delay is False
    cfg = config_from_dict({"link": {"mac": "dcf", "dcf": {"propagation_delay": True}}})
    assert cfg.link.dcf.propagation_delay is True
    with pytest.raises(InputError):
        config_from_dict({"link": {"dcf": {"propagation_delay": "sometimes"}}})


def test_kernel_advance_moves_the_clock_only_when_nothing_comes_first() -> None:
    k = Kernel()
    seen = []

    def first(_):
        stamp = k.stamp()  # entries scheduled from here on come after the stamped work
        moved = k.advance(1.5, stamp)  # 2.0 is next: may advance
        seen.append(("first", k.now, moved))
        moved = k.advance(2.0, stamp)  # the entry at 2.0 was scheduled before the stamp
        seen.append(("at 2.0", k.now, moved))
        k.schedule(1.7, lambda _: seen.append(("later", k.now, None)))
        moved = k.advance(1.7, stamp)  # scheduled after the stamp: the stamped work first
        seen.append(("at 1.7", k.now, moved))

    k.schedule(1.0, first)
    k.schedule(2.0, lambda _: seen.append(("second", k.now, None)))
    k.run(3.0)
    assert seen == [
        ("first", 1.5, True),
        ("at 2.0", 1.5, False),
        ("at 1.7", 1.7, True),
        ("later", 1.7, None),
        ("second", 2.0, None),
    ]
    k2 = Kernel()
    k2.schedule(1.0, lambda _: seen.append(("horizon", k2.advance(1.2, k2.stamp()))))
    k2.run(1.1)
    assert seen[-1] == ("horizon", False)


def test_stamped_entries_run_in_stamp_order_at_equal_times() -> None:
    k = Kernel()
    order = []
    stamp = k.stamp()
    k.schedule(1.0, lambda _: order.append("scheduled after the stamp"))
    k.schedule_stamped(1.0, stamp, lambda _: order.append("stamped"))
    k.run(2.0)
    assert order == ["stamped", "scheduled after the stamp"]
