"""Contact time (Eq. 7-8, Fig. 2)."""

from __future__ import annotations

import math

import pytest

from ugvnet.errors import InputError
from ugvnet.routing.locpred.contact import ContactTable, sample_of, sample_start, sample_window


def run_fig2(expiry: int = 2, last: int = 20) -> tuple[list[int], list[int]]:
    """Neighbour 7 in range (one Hello per sample) from sample 5 to 10 (Fig. 2).

    Returns c_uv(k) for k = 0..last and the sample at which 7 expired (or [])."""
    table = ContactTable(expiry_samples=expiry)
    trace, expired_at = [], []
    for k in range(last + 1):
        if 7 in table.expire(k):
            expired_at.append(k)
        if 5 <= k <= 10:
            table.heard(7, k)
        trace.append(table.contact(7))
    return trace, expired_at


def test_fig2_rises_by_one_per_sample_then_flat_then_expires():
    trace, expired_at = run_fig2(expiry=2)
    assert trace[:5] == [0] * 5  # before k_in
    assert trace[5:11] == [1, 2, 3, 4, 5, 6]  # +1 per sample from k_in = 5 to k_out = 10
    assert trace[11:13] == [6, 6]  # flat after k_out while not yet expired
    # Silent samples 11 and 12 -> expires at the start of sample 13.
    assert expired_at == [13]
    assert trace[13:] == [0] * (len(trace) - 13)


@pytest.mark.parametrize("expiry", [1, 2, 3, 5])
def test_expiry_follows_configured_silent_samples(expiry):
    _, expired_at = run_fig2(expiry=expiry)
    assert expired_at == [10 + expiry + 1]


def test_reentry_counts_from_zero():
    table = ContactTable(expiry_samples=2)
    for k in range(5, 11):
        table.heard(7, k)
    assert table.contact(7) == 6
    assert table.expire(13) == [7]
    assert table.heard(7, 15) == 1
    assert table.record(7).k_in == 15
    assert table.heard(7, 16) == 2


def test_reentry_without_expire_call_still_restarts():
    # A Hello after a silent gap longer than the expiry restarts even if expire() was late.
    table = ContactTable(expiry_samples=2)
    table.heard(3, 0)
    table.heard(3, 1)
    assert table.heard(3, 5) == 1


def test_short_gap_keeps_counting():
    # One lost Hello (silent for 1 < 2 samples) does not break the contact; the lost sample
    # is not counted (c_H = 0 there).
    table = ContactTable(expiry_samples=2)
    table.heard(3, 0)
    table.heard(3, 1)
    assert table.expire(3) == []
    assert table.heard(3, 3) == 3


def test_several_hellos_in_one_sample_count_once():
    table = ContactTable()
    assert table.heard(2, 4) == 1
    assert table.heard(2, 4) == 1
    assert table.heard(2, 5) == 2


def test_ranked_by_contact_then_address_with_exclusions():
    table = ContactTable()
    for k in range(4):
        table.heard(9, k)
    for k in range(2, 4):
        table.heard(1, k)
        table.heard(4, k)
    assert table.ranked() == [9, 1, 4]
    assert table.ranked(exclude={9}) == [1, 4]
    assert table.neighbours() == [1, 4, 9]
    assert table.remove(1) and not table.remove(1)
    assert 1 not in table and len(table) == 2


def test_sample_of_boundaries():
    assert sample_of(0.0, 1.0) == 0
    assert sample_of(0.999, 1.0) == 0
    assert sample_of(3.0, 1.0) == 3
    assert sample_of(0.3 * 10, 0.3) == 10  # float rounding at a boundary


@pytest.mark.parametrize("interval", [1.0, 0.1, 0.3, 2.5, 1e-3])
def test_sample_start_is_the_exact_first_time_of_each_sample(interval):
    # the window [sample_start(k), sample_start(k + 1)) is exactly sample_of's k: the start
    # is in sample k and the float just below it is still in sample k - 1
    for k in [*range(0, 3000, 7), 10**6]:
        start = sample_start(k, interval)
        assert sample_of(start, interval) == k
        assert sample_of(math.nextafter(start, -math.inf), interval) == k - 1
    assert sample_start(1, 1.0) == pytest.approx(1.0 - 1e-9)  # the boundary slack


def test_sample_window_is_sample_of_k_whichever_interval_asked_before():
    # callers with different intervals and samples in turn: the remembered window of one
    # call never answers another; each window holds exactly the times of its sample
    asks = [(k, interval) for k in (0, 1, 1, 2, 999) for interval in (1.0, 0.3, 1.0, 2.5)]
    for k, interval in asks:
        lo, hi = sample_window(k, interval)
        assert (
            sample_of(lo, interval) == k and sample_of(math.nextafter(hi, -math.inf), interval) == k
        )
        assert sample_of(math.nextafter(lo, -math.inf), interval) == k - 1
        assert sample_of(hi, interval) == k + 1


def test_bad_expiry_is_input_error():
    with pytest.raises(InputError, match="expiry_samples"):
        ContactTable(expiry_samples=0)


def test_expire_records_returns_final_contact():
    table = ContactTable(expiry_samples=2)
    for k in range(5, 11):
        table.heard(7, k)
    table.heard(8, 12)
    recs = table.expire_records(13)
    assert [(r.k_in, r.count) for r in recs] == [(5, 6)]
    assert table.neighbours() == [8]
