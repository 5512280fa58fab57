"""``benchmarks/validate_ns3.py --fates``: the stuck periods of docs/ns3-validation.md,
item 11 (a source is stuck during 20 or more consecutive MAC drops of its own data
packets, each drop at most 0.3 s after the previous one)."""

import pytest


def drops(first_gen_s: float, count: int, lag_s: float = 0.05, every_s: float = 0.25):
    """``count`` packets generated every 250 ms from ``first_gen_s``, each dropped by the
    MAC ``lag_s`` after its generation: ``(drop time, generation time)``."""
    return [(first_gen_s + k * every_s + lag_s, first_gen_s + k * every_s) for k in range(count)]


def test_twenty_consecutive_drops_make_a_period_nineteen_do_not(v) -> None:
    assert v.stuck_periods(drops(10.0, 19)) == []
    (period,) = v.stuck_periods(drops(10.0, 20))
    assert period == (10.0, 10.0 + 19 * 0.25, 20)  # generation times of first and last


def test_a_gap_over_0_3_s_splits_the_run(v) -> None:
    # 15 drops, then 0.5 s without one (two packets delivered), then 15 more: two runs of
    # 15, neither a stuck period; with the gap at 0.25 s they are one run of 30
    split = drops(10.0, 15) + drops(10.0 + 15 * 0.25 + 0.5, 15)
    assert v.stuck_periods(split) == []
    joined = drops(10.0, 30)
    assert [n for _, _, n in v.stuck_periods(joined)] == [30]
    # the order the drops are given in does not matter
    assert v.stuck_periods(list(reversed(joined))) == v.stuck_periods(joined)


def test_summary_counts_time_and_packets_inside_and_outside(v) -> None:
    periods = v.stuck_periods(drops(10.0, 40))  # packets generated 10.0 .. 19.75 s
    # 100 packets every 250 ms from 1 s; those in the period are lost, the others delivered
    gen = [1.0 + 0.25 * k for k in range(100)]
    packets = [(t, not 10.0 <= t <= 19.75) for t in gen]
    s = v.stuck_summary(periods, packets)
    assert s["stuck_s"] == pytest.approx(40 * 0.25)  # 40 packets of 250 ms each
    assert (s["periods"], s["sent"], s["sent_stuck"]) == (1, 100, 40)
    assert (s["sent_outside"], s["delivered_outside"]) == (60, 60)
