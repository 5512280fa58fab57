"""The optional carrier-sense MAC (``link.mac = "csma"``), driven by small static layouts
and fake routers, plus whole-run checks against the default ``mac = "ideal"``."""

import json

import numpy as np
import pytest

from ugvnet.cli.app import main as cli_main
from ugvnet.errors import InputError
from ugvnet.mobility.static import StaticMobility
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.simulation import simulate

from .fakes import StaticRouteRouter

# two CBR flows into node 1 from its neighbours 0 and 2; both sources generate their
# packets at the same instants, so both frames are queued at once every time
INTO_MIDDLE = {(0, 1): 1, (2, 1): 1}


def run_two_senders(spacing_m: float, link: dict, seed: int = 1, duration_s: float = 3.0):
    """Nodes 0, 1, 2 on a line ``spacing_m`` apart; flows 0 -> 1 and 2 -> 1 (4 pkt/s)."""
    cfg = config_from_dict(
        {
            "nodes": 3,
            "duration_s": duration_s,
            "seed": seed,
            "link": {"collisions": True, **link},
            "traffic": {"flows": [{"src": 0, "dst": 1}, {"src": 2, "dst": 1}], "start_s": 1.0},
        }
    )
    mob = StaticMobility(np.column_stack([np.arange(3) * spacing_m, np.zeros(3)]), duration_s)
    res = simulate(
        cfg,
        mobility=mob,
        router_factory=lambda a, p: StaticRouteRouter(a, {"next_hop": INTO_MIDDLE}),
    )
    return res


def airtime_s(link, ip_bytes: int) -> float:
    """Air time of one frame under csma: preamble + bytes (no constant access delay)."""
    return link.phy_preamble_s + 8 * (ip_bytes + link.mac_overhead_bytes) / link.data_rate_bps


def test_senders_in_mutual_sensing_range_take_turns_instead_of_colliding() -> None:
    res = run_two_senders(100.0, {"mac": "csma"})
    m = res.metrics
    link = res.config.link
    assert m["sent"] == 16
    assert m["pdr"] == 1.0
    assert m["link"]["collisions"] == 0
    assert m["link"]["unicast_failed_attempts"] == 0
    air = airtime_s(link, 512 + 28)
    # per generation instant: the two hops, one after the other
    starts: dict[float, list[float]] = {}
    for uid, (src, _dst, created) in enumerate((g[2], g[3], g[4]) for g in res.generated):
        (hop,) = res.paths[uid]
        assert hop[1] == src and hop[2] == 1
        starts.setdefault(created, []).append(hop[0])
    assert len(starts) == 8
    for created, (a, b) in starts.items():
        first, second = sorted((a, b))
        # the first waited DIFS + its backoff on an idle medium
        slots_first = (first - created - link.difs_s) / link.slot_s
        assert slots_first == pytest.approx(round(slots_first), abs=1e-6)
        assert 0 <= round(slots_first) <= link.cw_min
        # the second deferred to the end of the first's frame and ACK, then DIFS + the rest
        # of its (frozen) backoff
        idle_from = first + air + link.ack_s
        rest = (second - idle_from - link.difs_s) / link.slot_s
        assert rest == pytest.approx(round(rest), abs=1e-6)
        assert 0 <= round(rest) <= link.cw_min
        # frozen, not redrawn: the slots the second counted before the first began plus
        # those after make up one draw from U{0..CW}
        assert round(slots_first) + round(rest) <= link.cw_min


def test_without_carrier_sense_the_same_frames_collide() -> None:
    # the baseline of the test above: no contention, both start together and collide at 1
    res = run_two_senders(100.0, {"mac": "ideal"})
    assert res.metrics["link"]["collisions"] > 0
    assert res.metrics["link"]["unicast_failed_attempts"] > 0


def test_backoffs_ending_in_the_same_slot_still_collide() -> None:
    # CW = 0 on the first attempt: both wait exactly DIFS and start in the same slot
    res = run_two_senders(100.0, {"mac": "csma", "cw_min": 0})
    m = res.metrics
    assert m["link"]["collisions"] >= 2 * 8  # every first attempt, at both frames
    # the retries draw from CW = 1, 3, ...: they separate and the frames get through
    assert m["pdr"] == 1.0


def test_hidden_terminals_still_collide_at_the_middle_node() -> None:
    # 0 and 2 are 400 m apart: out of each other's sensing range (300 m); 1 hears both
    hidden = run_two_senders(200.0, {"mac": "csma", "carrier_sense_range_m": 300.0})
    assert hidden.metrics["link"]["collisions"] > 0
    assert hidden.metrics["link"]["unicast_failed_attempts"] > 0
    # the same layout with a sensing range covering both senders: no collision at all
    sensed = run_two_senders(200.0, {"mac": "csma", "carrier_sense_range_m": 450.0})
    assert sensed.metrics["link"]["collisions"] == 0
    assert sensed.metrics["pdr"] == 1.0


def test_default_sensing_range_is_twice_the_radio_range() -> None:
    # 400 m apart with a 250 m range: hidden for a 300 m sensing range (above), sensed
    # with the default 2 x 250 m
    res = run_two_senders(200.0, {"mac": "csma"})
    assert res.metrics["link"]["collisions"] == 0


def rwp_config(link: dict, **extra):
    return config_from_dict(
        {"nodes": 50, "duration_s": 40.0, "seed": 3, "link": link, "traffic": {"pairs": 2}} | extra
    )


def comparable(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in ("wall_s", "events_per_s")}


def test_mac_ideal_is_the_default_and_changes_nothing(tmp_path) -> None:
    omitted = simulate(rwp_config({"collisions": True}, outputs={"pcap": str(tmp_path / "a.pcap")}))
    explicit = simulate(
        rwp_config({"collisions": True, "mac": "ideal"}, outputs={"pcap": str(tmp_path / "b.pcap")})
    )
    assert omitted.config.link.mac == "ideal"
    assert comparable(omitted.metrics) == comparable(explicit.metrics)
    assert (tmp_path / "a.pcap").read_bytes() == (tmp_path / "b.pcap").read_bytes()


def test_csma_is_deterministic_and_differs_from_no_contention(tmp_path) -> None:
    runs = [
        simulate(
            rwp_config(
                {"collisions": True, "mac": "csma"},
                outputs={"pcap": str(tmp_path / f"{i}.pcap")},
            )
        )
        for i in range(2)
    ]
    assert comparable(runs[0].metrics) == comparable(runs[1].metrics)
    assert (tmp_path / "0.pcap").read_bytes() == (tmp_path / "1.pcap").read_bytes()
    plain = simulate(rwp_config({"collisions": True}))
    assert comparable(plain.metrics) != comparable(runs[0].metrics)


def test_carrier_sense_reduces_collisions_in_an_aodv_run() -> None:
    collisions_only = simulate(rwp_config({"collisions": True})).metrics
    with_csma = simulate(rwp_config({"collisions": True, "mac": "csma"})).metrics
    assert with_csma["sent"] == collisions_only["sent"] > 0
    assert collisions_only["link"]["collisions"] > 0
    assert with_csma["link"]["collisions"] < collisions_only["link"]["collisions"]
    assert with_csma["received"] > 0


def test_bad_mac_settings_are_input_errors() -> None:
    with pytest.raises(InputError) as err:
        config_from_dict({"link": {"mac": "aloha"}})
    assert "link.mac" in str(err.value)
    with pytest.raises(InputError) as err:
        config_from_dict({"link": {"carrier_sense_range_m": 0.0}})
    assert "carrier_sense_range_m" in str(err.value)


def test_cli_runs_with_csma_and_collisions(capsys) -> None:
    cli_main(["simulate", "-n", "20", "-d", "10", "--mac", "csma", "--collisions", "--json"])
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["nodes"] == 20 and metrics["sent"] > 0
    # the option reached the link layer: the same run without it differs
    cli_main(["simulate", "-n", "20", "-d", "10", "--collisions", "--json"])
    plain = json.loads(capsys.readouterr().out)
    assert comparable(plain) != comparable(metrics)


def test_cli_rejects_an_unknown_mac_with_status_2(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["simulate", "-n", "5", "-d", "2", "--mac", "aloha"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--mac" in err and len(err.strip().splitlines()) == 1
