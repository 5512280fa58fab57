"""The ``dcf`` MAC against the timeline of IEEE 802.11-2016 §10.3 (802.11b numbers written
out in dcfharness from the standard, not taken from the code)."""

import numpy as np
import pytest

from ugvnet.routing.base import BROADCAST

from .dcfharness import (
    ACK_AIR,
    ACK_TIMEOUT,
    DIFS,
    EIFS,
    SIFS,
    SLOT,
    Harness,
    data_air,
)

IP_512 = 512 + 28


def test_one_unicast_exchange_takes_difs_backoff_plcp_data_sifs_ack_exactly() -> None:
    h = Harness([[0, 0], [100, 0]])
    h.send_at(0.0, 0, 1)
    h.send_at(0.0, 0, 1)  # queued behind the first: waits for the post-backoff
    h.run(0.1)
    data = h.frames(0, "DATA")
    acks = h.frames(1, "ACK")
    assert len(data) == 2 and len(acks) == 2
    # the first frame finds a medium idle for longer than DIFS: it goes at once
    assert data[0].t_start == 0.0
    assert data[0].t_end == pytest.approx(data_air(IP_512, 11e6), abs=1e-12)
    assert acks[0].t_start == pytest.approx(data[0].t_end + SIFS, abs=1e-12)
    assert acks[0].t_end - acks[0].t_start == pytest.approx(ACK_AIR, abs=1e-12)
    # the second: DIFS + post-backoff (drawn from CW = 31) + PLCP + DATA + SIFS + ACK
    (k,) = h.backoff_draws([31])
    exchange = DIFS + k * SLOT + data_air(IP_512, 11e6) + SIFS + ACK_AIR
    assert acks[1].t_end - acks[0].t_end == pytest.approx(exchange, abs=1e-12)
    assert data[1].t_start == pytest.approx(acks[0].t_end + DIFS + k * SLOT, abs=1e-12)
    assert [t for t, _ in h.sinks[1].received] == pytest.approx([data[0].t_end, data[1].t_end])
    assert h.sinks[0].done == pytest.approx([acks[0].t_end, acks[1].t_end])


def _seed_with_equal_first_draws() -> int:
    """A seed whose MAC generator draws the same backoff twice from U{0..31} (found here
    with an independent copy of the generator, so the scenario below is exact)."""
    for seed in range(1000):
        rng = np.random.default_rng(seed).spawn(1)[0]
        a, b = rng.integers(0, 32, size=2)
        if a == b and a > 0:
            return seed
    raise AssertionError("no seed found")


def test_backoffs_ending_in_the_same_slot_collide_and_both_retry_with_doubled_cw() -> None:
    # 0 and 2 send to 1; they hear each other (200 m). Node 3 broadcasts first, so both
    # find the medium busy and draw a backoff: the same one, by the choice of seed
    seed = _seed_with_equal_first_draws()
    h = Harness([[0, 0], [100, 0], [200, 0], [100, 50]], seed=seed)
    h.send_at(0.0, 3, BROADCAST, 100)
    h.send_at(100e-6, 0, 1)
    h.send_at(100e-6, 2, 1)
    h.run(0.5)
    first = [h.frames(s, "DATA")[0] for s in (0, 2)]
    k, _, _, retry_a, retry_b = h.backoff_draws([31, 31, 31, 63, 63])
    busy_end = h.frames(3)[0].t_end
    for f in first:
        assert f.t_start == pytest.approx(busy_end + DIFS + k * SLOT, abs=1e-12)
    # both corrupted at 1: no ACK, both time out and retry
    assert h.metrics.unicast_failed_attempts == 2
    assert all(f.serial not in {s for _, s in h.decoded} for f in first)
    early, late = sorted((h.frames(s, "DATA")[1] for s in (0, 2)), key=lambda f: f.t_start)
    timeout = first[0].t_end + ACK_TIMEOUT
    # the retries count their backoffs from the timeout (the medium has been idle for DIFS
    # by then; node 3's post-backoff is the third draw), from the doubled window CW = 63
    short, long = sorted([retry_a, retry_b])
    assert early.t_start == pytest.approx(timeout + short * SLOT, abs=1e-12)
    # the other froze with long - short slots left and counts them after the exchange
    ack = next(a for a in h.frames(1, "ACK") if a.t_start > early.t_start)
    assert late.t_start == pytest.approx(ack.t_end + DIFS + (long - short) * SLOT, abs=1e-12)


def test_a_hidden_terminal_loses_frames_carrier_sense_cannot_prevent() -> None:
    # 0 and 2 are 400 m apart (range 250 m): neither senses the other; 1 hears both
    h = Harness([[0, 0], [200, 0], [400, 0]])
    for j in range(20):
        h.send_at(j * 0.004, 0, 1)
        h.send_at(j * 0.004, 2, 1)
    h.run(1.0)
    a, c = h.frames(0, "DATA"), h.frames(2, "DATA")
    overlapping = [(x, y) for x in a for y in c if x.t_start < y.t_end and y.t_start < x.t_end]
    assert overlapping
    lost = {s for node, s in h.errored if node == 1}
    assert any(x.serial in lost or y.serial in lost for x, y in overlapping)
    assert h.metrics.unicast_failed_attempts > 0
    # the same pair in sensing range (200 m apart, 1 in the middle): no DATA overlaps
    h2 = Harness([[0, 0], [100, 0], [200, 0]])
    for j in range(20):
        h2.send_at(j * 0.004, 0, 1)
        h2.send_at(j * 0.004, 2, 1)
    h2.run(1.0)
    a2, c2 = h2.frames(0, "DATA"), h2.frames(2, "DATA")
    same_slot = [(x, y) for x in a2 for y in c2 if x.t_start < y.t_end and y.t_start < x.t_end]
    # only same-slot starts can overlap when both sense each other
    assert all(abs(x.t_start - y.t_start) < 1e-9 for x, y in same_slot)
    assert len(same_slot) < len(overlapping)


# --------------------------------------------------------------------------- capture
# Rician channel with K = 1e8: fading is negligible (gain within 1e-3 of 1), so received
# powers follow P(d) = P_R - 30 log10(d / 250 m), P_R = -82 dBm at the range.
QUIET = {"model": "rician", "k_factor": 1e8, "path_loss_exponent": 3.0}


def _capture_run(margin_db):
    # 0 (weak, 240 m from 1) broadcasts first; 2 (30 m from 1, 270 m from 0: it cannot
    # sense 0) broadcasts 100 us later
    phy = {} if margin_db is None else {"capture_margin_db": margin_db}
    h = Harness([[-240, 0], [0, 0], [30, 0]], link={"phy": phy}, channel=QUIET)
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(100e-6, 2, BROADCAST, 100)
    h.run(0.1)
    weak, strong = h.frames(0)[0], h.frames(2)[0]
    assert strong.t_start == pytest.approx(100e-6) and strong.t_start < weak.t_end
    got = {s for node, s in h.decoded if node == 1}
    return weak.serial in got, strong.serial in got


def test_capture_rule_a_stronger_late_frame_is_captured_only_above_the_margin() -> None:
    # powers at 1: weak -82 + 30 log10(250/240) = -81.5 dBm, strong -82 + 30 log10(250/30)
    # = -54.4 dBm: 27.1 dB apart
    assert _capture_run(None) == (False, False)  # no capture: the weak one is corrupted
    # (SINR -27 dB < -3.4 dB, the 1 Mb/s threshold), the strong one never locked
    assert _capture_run(10.0) == (False, True)  # 27 dB >= 10 dB: switch to the strong one
    assert _capture_run(30.0) == (False, False)  # 27 dB < 30 dB: no switch


def test_a_frame_alone_at_the_same_distance_is_decoded() -> None:
    # the baseline of the capture test: the weak frame alone gets through (SNR 12.5 dB)
    h = Harness([[-240, 0], [0, 0], [30, 0]], channel=QUIET)
    h.send_at(0.0, 0, BROADCAST, 100)
    h.run(0.1)
    assert (1, h.frames(0)[0].serial) in h.decoded


# --------------------------------------------------------------------------- EIFS
def _eifs_run(with_hidden_pair: bool):
    # 0 and 2 are hidden from each other and broadcast at once; 1 hears both, equally
    # strong (SINR 0 dB: corrupted at 11 Mb/s, so broadcasts go at 11 Mb/s here; EIFS still
    # counts the ACK at 1 Mb/s). 1 gets a frame during them: busy, so it draws a backoff
    h = Harness([[0, 0], [200, 0], [400, 0], [200, 200]], link={"dcf": {"basic_rate_bps": 11e6}})
    h.send_at(0.0, 0, BROADCAST, 100)
    if with_hidden_pair:
        h.send_at(0.0, 2, BROADCAST, 100)
    h.send_at(50e-6, 1, 3)
    h.run(0.1)
    (k,) = h.backoff_draws([31])
    busy_end = h.frames(0)[0].t_end
    return h, h.frames(1, "DATA")[0].t_start - busy_end, k


def test_eifs_follows_a_corrupted_frame_and_difs_a_correct_one() -> None:
    h, wait, k = _eifs_run(True)
    assert (1, h.frames(0)[0].serial) in h.errored
    assert wait == pytest.approx(EIFS + k * SLOT, abs=1e-12)
    h, wait, k = _eifs_run(False)
    assert (1, h.frames(0)[0].serial) in h.decoded
    assert wait == pytest.approx(DIFS + k * SLOT, abs=1e-12)


def test_the_retry_limit_ends_in_link_failure() -> None:
    h = Harness([[0, 0], [1000, 0]])  # 1 is out of range: no ACK ever
    frame = h.send_at(0.0, 0, 1)
    h.run(2.0)
    data = h.frames(0, "DATA")
    assert len(data) == 7  # dot11ShortRetryLimit = 7 transmissions
    assert [t for t, _ in h.sinks[0].failed] == pytest.approx([data[-1].t_end + ACK_TIMEOUT])
    assert h.sinks[0].failed[0][1] is frame
    assert h.metrics.link_failures == 1 and h.metrics.unicast_failed_attempts == 7
    # each retry's backoff from the doubled window: 63, 127, ..., 1023, 1023
    waits = [
        round((b.t_start - (a.t_end + ACK_TIMEOUT)) / SLOT)
        for a, b in zip(data[:-1], data[1:], strict=True)
    ]
    assert waits == h.backoff_draws([63, 127, 255, 511, 1023, 1023])


def test_the_retry_limit_is_a_parameter() -> None:
    h = Harness([[0, 0], [1000, 0]], link={"dcf": {"short_retry_limit": 2}})
    h.send_at(0.0, 0, 1)
    h.run(1.0)
    assert len(h.frames(0, "DATA")) == 2 and len(h.sinks[0].failed) == 1


def test_the_nav_defers_a_third_node_that_cannot_hear_the_ack() -> None:
    # 2 hears 0's DATA (200 m) but not 1's ACK (400 m): only the NAV keeps it quiet
    h = Harness([[0, 0], [200, 0], [-200, 0], [-200, 100]])
    h.send_at(0.0, 0, 1)
    h.send_at(100e-6, 2, 3)
    h.run(0.1)
    data = h.frames(0, "DATA")[0]
    ack = h.frames(1, "ACK")[0]
    third = h.frames(2, "DATA")[0]
    nav_end = data.t_end + SIFS + ACK_AIR  # Duration of the DATA = SIFS + ACK
    (k,) = h.backoff_draws([31])
    assert third.t_start == pytest.approx(nav_end + DIFS + k * SLOT, abs=1e-12)
    assert third.t_start > ack.t_end
    assert (0, ack.serial) in h.decoded


def test_a_broadcast_at_1_mbps_occupies_the_air_for_exactly_its_airtime() -> None:
    h = Harness([[0, 0], [100, 0]])
    h.send_at(0.0, 0, BROADCAST, 64)
    h.run(0.1)
    (b,) = h.frames(0)
    assert b.kind == "DATA" and b.dst == BROADCAST
    assert b.t_end - b.t_start == pytest.approx(192e-6 + (64 + 28 + 36) * 8 / 1e6, abs=1e-12)
    assert not h.frames(1)  # no ACK, no retry
    assert h.sinks[0].done == pytest.approx([b.t_end])


def test_rts_cts_precedes_long_frames_and_sets_the_nav() -> None:
    h = Harness([[0, 0], [200, 0], [400, 0]], link={"dcf": {"rts_threshold_bytes": 100}})
    h.send_at(0.0, 0, 1)
    h.run(0.1)
    kinds = [(f.sender, f.kind) for f in h.on_air]
    assert kinds == [(0, "RTS"), (1, "CTS"), (0, "DATA"), (1, "ACK")]
    rts, cts, data, ack = h.on_air
    assert cts.t_start == pytest.approx(rts.t_end + SIFS, abs=1e-12)
    assert data.t_start == pytest.approx(cts.t_end + SIFS, abs=1e-12)
    assert ack.t_start == pytest.approx(data.t_end + SIFS, abs=1e-12)
    # node 2 hears only the CTS: its NAV covers the DATA and the ACK
    assert h.mac.nav_until[2] == pytest.approx(ack.t_end, abs=1e-12)
    # short frames go without RTS
    h2 = Harness([[0, 0], [200, 0]], link={"dcf": {"rts_threshold_bytes": 1000}})
    h2.send_at(0.0, 0, 1)
    h2.run(0.1)
    assert [f.kind for f in h2.on_air] == ["DATA", "ACK"]


def test_a_retry_after_a_lost_ack_is_acknowledged_but_delivered_once() -> None:
    # 2 is too weak at 0 to be sensed (-82.5 dBm < -82 dBm) but spoils 1's ACKs there
    # (SINR about 3.4 dB < 10 dB: ACKs at 11 Mb/s here); 1 still decodes 0's DATA at 1 Mb/s
    # (about 10 dB >= -3.4 dB)
    h = Harness(
        [[0, 0], [200, 0], [-260, 0]],
        link={"dcf": {"data_rate_bps": 1e6, "basic_rate_bps": 11e6}},
        channel=QUIET,
    )
    h.send_at(0.0, 0, 1)
    h.send_at(4e-3, 2, BROADCAST, 1400)  # 4.0 to 5.26 ms: over the ACK (4.81 to 5.02 ms)
    h.run(0.5)
    data = h.frames(0, "DATA")
    assert len(data) >= 2
    assert len([s for node, s in h.decoded if node == 1 and s in {f.serial for f in data}]) >= 2
    assert len(h.sinks[1].received) == 1  # the copies were recognised by sequence number
    assert h.mac.counters["duplicates_discarded"] == len(data) - 1 - sum(
        1 for f in data if (1, f.serial) not in h.decoded
    )
    assert not h.sinks[0].failed and h.sinks[0].done
