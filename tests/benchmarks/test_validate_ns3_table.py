"""``benchmarks/validate_ns3.py``'s table: the per-N means, the median delay and the CPU
per datagram, checked on runs whose values are worked out by hand."""

import pytest

COUNTS = ("rreq", "rrep", "rerr", "rrep_ack", "hello", "data_tx")


def _metrics(cpu_s, datagrams_each, delay_mean, delay_median, *, ns3=False):
    m = {
        "pdr": 0.5,
        "delay_ms_mean": delay_mean,
        "delay_ms_p50": delay_median,
        "cpu_s": cpu_s,
        **dict.fromkeys(COUNTS, datagrams_each),
    }
    if ns3:
        m |= {"reachable_frac_ns3_positions": 0.9, "max_position_error_m": 1e-7}
    else:
        m |= {"reachable_frac": 1.0, "reachable_instant_frac": 0.9}
    return m


def _run(seed, ugvnet, ns3):
    return {"nodes": 50, "seed": seed, "ugvnet": ugvnet, "ns3_static": ns3}


def test_cpu_per_datagram_divides_summed_cpu_by_summed_datagrams(v) -> None:
    runs = [
        # ugvnet: 1 s for 6 x 100 datagrams, 3 s for 6 x 300; ns-3: 10 s and 30 s for 4x
        _run(1, _metrics(1.0, 100, 50.0, 4.0), _metrics(10.0, 400, 70.0, 6.0, ns3=True)),
        _run(2, _metrics(3.0, 300, 150.0, 8.0), _metrics(30.0, 1200, 130.0, 10.0, ns3=True)),
    ]
    (row,) = v.summarize(runs, ["static"])
    # 4 s over 2400 datagrams; 40 s over 9600
    assert row["ugvnet_cpu_us_per_datagram"] == pytest.approx(1e6 * 4.0 / 2400)
    assert row["ns3_static_cpu_us_per_datagram"] == pytest.approx(1e6 * 40.0 / 9600)
    assert row["cpu_ratio"] == pytest.approx(10.0)  # per run: 20 s against 2 s
    assert row["cpu_ratio_per_datagram"] == pytest.approx(2.5)  # ns-3 did 4x the work
    assert row["ugvnet_delay_ms_p50"] == pytest.approx(6.0)
    assert row["ns3_static_delay_ms_p50"] == pytest.approx(8.0)
    table = v.format_table([row], ["static"], "dcf")
    assert "| 6.0 / 8.0 |" in table and "| 10.0x |" in table and "| 2.5x |" in table


def test_median_delay_is_the_median_over_the_runs(v) -> None:
    # a run whose median packet waited seconds for a route does not carry the column
    runs = [
        _run(
            s,
            _metrics(
                1.0,
                100,
                50.0,
                d,
            ),
            _metrics(10.0, 400, 70.0, 3.0, ns3=True),
        )
        for s, d in ((1, 2.0), (2, 3.0), (3, 4000.0))
    ]
    (row,) = v.summarize(runs, ["static"])
    assert row["ugvnet_delay_ms_p50"] == pytest.approx(3.0)
    assert row["ugvnet_delay_ms_mean"] == pytest.approx(50.0)  # means stay means


def test_a_cache_without_data_counts_leaves_the_per_datagram_column_empty(v) -> None:
    old = _metrics(10.0, 400, 70.0, 6.0, ns3=True)
    del old["data_tx"]
    (row,) = v.summarize([_run(1, _metrics(1.0, 100, 50.0, 4.0), old)], ["static"])
    assert row["ns3_static_cpu_us_per_datagram"] is None
    assert row["cpu_ratio_per_datagram"] is None
    assert "| - |" in v.format_table([row], ["static"], "dcf")


def test_ns3_median_delay_is_the_median_of_its_packets(v) -> None:
    spec = {
        "gen_time_s": [1.0, 1.25, 1.5, 1.75],
        "gen_flow": [0, 0, 0, 0],
        "flows": [[0, 1]],
        "sample_time_s": [1.0, 1.25, 1.5, 1.75],
        "range_m": 250.0,
    }
    positions = [[[0.0, 0.0], [100.0, 0.0]]] * 4
    ns3 = {
        "received_index": [0, 1, 3],
        "delay_s": [0.004, 0.010, 0.002],
        "positions_m": positions,
        **dict.fromkeys(COUNTS, 0),
        "cpu_s": 1.0,
    }
    out = v.compare({"spec": spec, "positions_m": positions}, ns3)
    assert out["delay_ms_p50"] == pytest.approx(4.0)
    assert out["delay_ms_mean"] == pytest.approx(16.0 / 3)
    assert out["pdr"] == pytest.approx(0.75)
