"""Properties of the ``dcf`` MAC over its interference PHY on random layouts and loads,
checked against an independent recomputation from the record of everything on the air."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ugvnet.cli.app import main as cli_main
from ugvnet.errors import InputError
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate
from ugvnet.routing.base import BROADCAST

from .dcfharness import Harness

# the PHY's default per-rate thresholds (dB) and thermal noise kTB + 7 dB over 22 MHz
THRESHOLD_DB = {1e6: -3.4, 2e6: 1.2, 5.5e6: 6.0, 11e6: 10.0}
NOISE_MW = 10 ** ((-174 + 10 * math.log10(22e6) + 7) / 10)

layouts = st.lists(
    st.tuples(st.floats(0, 600), st.floats(0, 400)), min_size=3, max_size=7, unique=True
)
loads = st.lists(
    st.tuples(st.integers(0, 6), st.integers(-1, 6), st.floats(0, 0.02)), min_size=1, max_size=25
)
channels = st.sampled_from(
    [{}, {"model": "rician", "k_factor": 3.0}, {"model": "rician", "k_factor": 0.0}]
)


def _run(positions, load, channel, capture, delay=False):
    n = len(positions)
    link: dict = {"phy": {"capture_margin_db": 6.0}} if capture else {}
    if delay:
        link["dcf"] = {"propagation_delay": True}
    h = Harness(positions, link=link, channel=channel, seed=7)
    for sender, dst, t in load:
        s, d = sender % n, dst % n if dst >= 0 else BROADCAST
        if d == s:
            d = BROADCAST
        h.send_at(t, s, d, 200)
    h.run(1.0)
    return h


def _rate(f) -> float:
    return 11e6 if f.kind == "DATA" and f.dst != BROADCAST else 1e6


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts, loads, channels, st.booleans(), st.booleans())
def test_no_node_decodes_while_it_transmits(positions, load, channel, capture, delay) -> None:
    # with link.dcf.propagation_delay the frame is at the node from start + d/c to end + d/c
    h = _run(positions, load, channel, capture, delay)
    by_serial = {f.serial: f for f in h.on_air}
    for node, serial in h.decoded:
        f = by_serial[serial]
        shift = f.arrival(node) - f.t_start
        for own in h.frames(node):
            assert not (own.t_start < f.t_end + shift and f.t_start + shift < own.t_end)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts, loads, channels, st.booleans(), st.booleans())
def test_every_reception_met_the_sinr_rule_at_every_instant(
    positions, load, channel, capture, delay
) -> None:
    h = _run(positions, load, channel, capture, delay)
    by_serial = {f.serial: f for f in h.on_air}

    def power_at(f, node):
        i = np.searchsorted(f.receivers, node)
        if i < f.receivers.size and f.receivers[i] == node:
            return float(f.power_mw[i])
        return 0.0

    def at_node(g, node):  # the interval in which g is on the air at node
        i = np.searchsorted(g.receivers, node)
        if i < g.receivers.size and g.receivers[i] == node:
            shift = float(g.delay_s[i])
            return g.t_start + shift, g.t_end + shift
        return math.inf, -math.inf

    for node, serial in h.decoded:
        f = by_serial[serial]
        signal = power_at(f, node)
        assert signal > 0
        f_start, f_end = at_node(f, node)
        # the interference sum only rises at arrivals: check at the frame's own arrival
        # and at every arrival inside it, with every frame on the air there at that instant
        spans = [(g, *at_node(g, node)) for g in h.on_air if g is not f]
        instants = [f_start] + [a for _, a, _ in spans if f_start < a < f_end]
        for tau in instants:
            interference = sum(power_at(g, node) for g, a, e in spans if a <= tau < e)
            sinr_db = 10 * math.log10(signal / (NOISE_MW + interference))
            assert sinr_db >= THRESHOLD_DB[_rate(f)] - 1e-9


def _digest_run(tmp_path, seed: int, name: str) -> tuple[dict, bytes]:
    pcap = tmp_path / f"{name}.pcap"
    cfg = config_from_dict(
        {
            "nodes": 20,
            "duration_s": 8.0,
            "seed": seed,
            "area": {"width_m": 800.0, "height_m": 600.0},
            "channel": {"model": "rician"},
            "link": {"mac": "dcf"},
            "traffic": {"pairs": 2, "rate_pps": 10.0},
            "outputs": {"pcap": str(pcap)},
        }
    )
    m = dict(simulate(cfg).metrics)
    for key in ("wall_s", "events_per_s"):
        m.pop(key)
    return m, pcap.read_bytes()


@settings(max_examples=3, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_same_seed_gives_identical_metrics_and_pcap_bytes(tmp_path_factory, seed) -> None:
    tmp = tmp_path_factory.mktemp("dcf")
    (m1, pcap1), (m2, pcap2) = _digest_run(tmp, seed, "a"), _digest_run(tmp, seed, "b")
    assert json.dumps(m1, sort_keys=True) == json.dumps(m2, sort_keys=True)
    assert pcap1 == pcap2 and len(pcap1) > 24
    assert m1["link"]["acks_sent"] > 0


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "args, field",
    [
        (["--mac", "dcf", "--data-rate", "3"], "link.dcf.data_rate_bps"),
        (["--mac", "dcf", "--basic-rate", "54"], "link.dcf.basic_rate_bps"),
        (["--mac", "dcf", "--retry-limit", "0"], "link.dcf.short_retry_limit"),
        (["--mac", "dcf", "--rts-threshold", "-1"], "link.dcf.rts_threshold_bytes"),
        (["--mac", "dcf", "--capture-margin", "-3"], "link.phy.capture_margin_db"),
        (["--mac", "tdma"], "--mac"),
    ],
)
def test_bad_link_options_give_one_line_and_exit_status_2(args, field, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["simulate", "-n", "5", "-d", "2", *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1


def test_negative_thresholds_in_a_config_file_exit_2(tmp_path, capsys) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[link]\nmac = 'dcf'\n[link.phy]\npreamble_detect_sinr_db = -4.0\n")
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["simulate", "-d", "2", "--config", str(cfg)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "link.phy.preamble_detect_sinr_db" in err and len(err.strip().splitlines()) == 1
    for bad in ({"capture_margin_db": -1.0}, {"interference_floor_db": -2.0}):
        with pytest.raises(InputError):
            config_from_dict({"link": {"phy": bad}})
    with pytest.raises(InputError):
        config_from_dict({"link": {"dcf": {"long_retry_limit": 0}}})


def test_cli_runs_dcf_with_its_options(tmp_path, capsys) -> None:
    cfg = tmp_path / "dense.toml"
    cfg.write_text("[area]\nwidth_m = 500.0\nheight_m = 400.0\n")
    args = ["simulate", "-n", "15", "-d", "6", "--config", str(cfg), "--mac", "dcf", "--json"]
    cli_main([*args, "--rts-threshold", "50"])
    m = json.loads(capsys.readouterr().out)
    assert m["sent"] > 0 and m["link"]["rts_sent"] > 0 and m["link"]["cts_sent"] > 0
    cli_main(args)
    plain = json.loads(capsys.readouterr().out)
    assert plain["link"]["rts_sent"] == 0 and plain["link"]["acks_sent"] > 0
