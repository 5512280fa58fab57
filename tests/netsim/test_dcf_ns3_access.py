"""``link.dcf.response_rate_bps`` and ``link.dcf.arrival_access = "defer"``: ns-3 3.44's
rate of ACK and CTS frames and its channel access for a frame that finds the medium idle.

The expected instants are derived here from the 802.11b numbers of dcfharness, the
distances and c. The ns-3 instants are what ns-3 3.44 (the ``ns3`` wheel, 802.11b ad hoc,
``ConstantRateWifiManager`` DsssRate11Mbps / DsssRate1Mbps, ``RangePropagationLossModel``
250 m, ``ConstantSpeedPropagationDelayModel``, static routes) logged with its
``PhyTxPsduBegin`` trace for a 512-byte UDP packet handed to node 0 at t = 1 s on the
same chain (docs/ns3-validation.md, item 18); ns-3 rounds each PPDU's duration up to a
whole microsecond, so they agree with the derivation to within a microsecond per frame."""

import numpy as np
import pytest

from ugvnet.errors import InputError
from ugvnet.netsim.config import config_from_dict
from ugvnet.netsim.frame import DATA, IP_UDP_HEADER_BYTES, Frame
from ugvnet.routing.base import BROADCAST, DataPacket

from .dcfharness import ACK_AIR, DIFS, EIFS, PLCP, SIFS, SLOT, Harness, Sink, data_air

C = 3e8
HOP = 200.0  # m: 0 - 1 - 2 on a line, neighbours only (250 m unit disk)
IP_512 = 512 + 28
ACK_11 = PLCP + 14 * 8 / 11e6  # 202.18 us
NS3 = {"response_rate_bps": 11e6, "arrival_access": "defer", "propagation_delay": True}
#: ns-3 3.44's PhyTxPsduBegin instants (ns) on the chain: 0's DATA, 1's ACK, 1's DATA
NS3_TIMELINE_NS = (1_000_050_000, 1_000_671_667, 1_000_924_667)
#: ... and with RTS/CTS above 100 bytes (``ns3_dcf_chain.py --rts-threshold 100``): 0's RTS,
#: 1's CTS, 0's DATA, 1's ACK, 1's RTS
NS3_RTS_TIMELINE_NS = (1_000_050_000, 1_000_412_667, 1_000_727_334, 1_001_349_001, 1_001_602_001)


class RelaySink(Sink):
    """Node 1 forwards every data frame it receives to node 2 at once, as a router."""

    def receive(self, frame, now, t_tx) -> None:
        super().receive(frame, now, t_tx)
        if self.address == 1 and frame.kind == DATA:
            packet = DataPacket(uid=99, src=0, dst=2, size_bytes=512, created_s=now)
            self.enqueue(Frame(DATA, 1, 2, 63, 512 + IP_UDP_HEADER_BYTES, None, packet), now)


def _chain(dcf: dict, seed: int = 1) -> Harness:
    h = Harness([[0, 0], [HOP, 0], [2 * HOP, 0]], link={"dcf": dcf}, seed=seed)
    h.sinks = [RelaySink(i, h.mac) for i in range(3)]
    h.mac.attach(h.sinks)
    h.send_at(1.0, 0, 1)
    h.run(1.1)
    return h


def test_with_ns3_access_the_relay_forwards_difs_after_its_ack_without_a_backoff() -> None:
    h = _chain(NS3)
    (first,) = h.frames(0, "DATA")
    (ack,) = h.frames(1, "ACK")
    (relayed,) = h.frames(1, "DATA")
    # the source's medium has been idle for 1 s: still DIFS from the frame's arrival
    assert first.t_start == pytest.approx(1.0 + DIFS, abs=1e-12)
    assert ack.t_start == pytest.approx(first.t_end + HOP / C + SIFS, abs=1e-12)
    # the ACK at 11 Mb/s, the rate of the DATA it answers
    assert ack.t_end - ack.t_start == pytest.approx(ACK_11, abs=1e-12)
    # the relay got the frame with its medium idle: DIFS after its own ACK, no backoff
    assert relayed.t_start == pytest.approx(ack.t_end + DIFS, abs=1e-12)
    ours = (first.t_start, ack.t_start, relayed.t_start)
    assert ours == pytest.approx([t * 1e-9 for t in NS3_TIMELINE_NS], abs=1.5e-6)
    assert (2, relayed.serial) in h.decoded


def test_with_ns3_access_rts_cts_follows_ns3s_timeline() -> None:
    h = _chain(NS3 | {"rts_threshold_bytes": 100})
    rts, relay_rts = h.frames(0, "RTS")[0], h.frames(1, "RTS")[0]
    (cts,) = h.frames(1, "CTS")
    (data,) = h.frames(0, "DATA")
    (ack,) = h.frames(1, "ACK")
    # RTS and CTS at 1 Mb/s (the CTS answers a 1 Mb/s frame), the ACK at the DATA's 11 Mb/s
    assert cts.t_end - cts.t_start == pytest.approx(PLCP + 14 * 8 / 1e6, abs=1e-12)
    assert ack.t_end - ack.t_start == pytest.approx(ACK_11, abs=1e-12)
    assert data.t_start == pytest.approx(cts.t_end + HOP / C + SIFS, abs=1e-12)
    assert relay_rts.t_start == pytest.approx(ack.t_end + DIFS, abs=1e-12)  # no backoff
    ours = (rts.t_start, cts.t_start, data.t_start, ack.t_start, relay_rts.t_start)
    assert ours == pytest.approx([t * 1e-9 for t in NS3_RTS_TIMELINE_NS], abs=1.5e-6)


def _eifs_run(eifs_start: str, handed_s: float) -> tuple[Harness, float]:
    # 0 and 2 are hidden from each other, 1 hears both equally (SINR 0 dB: corrupted at
    # 11 Mb/s, so broadcasts go at 11 Mb/s here); 2 starts 20 us after 0, outside the 4 us
    # preamble window, so 1 decodes 0's frame until it ends in error; 1 then gets a frame
    # for 3 (hidden from 0 and 2) at ``handed_s``. Returns the run and when 0's frame
    # ended at 1 (in error).
    dcf = NS3 | {"basic_rate_bps": 11e6, "eifs_start": eifs_start}
    h = Harness(
        [[0, 0], [HOP, 0], [2 * HOP, 0], [HOP, HOP]],
        link={"dcf": dcf, "phy": {"preamble_window_s": 4e-6}},
    )
    h.send_at(1.0, 0, BROADCAST, 100)
    h.send_at(1.0 + 20e-6, 2, BROADCAST, 100)
    h.send_at(handed_s, 1, 3)
    h.run(1.1)
    first = h.frames(0)[0]
    assert (1, first.serial) in h.errored
    return h, first.t_end + HOP / C


#: ns-3 3.44 on that layout (``RxError`` at node 1, then node 1's DATA), ns
NS3_EIFS_NS = {"rx_error": 1_000_362_667, "data_handed_400us": 1_000_726_667}


def test_with_error_end_the_eifs_runs_from_the_erroneous_frames_end_as_in_ns3() -> None:
    h, error_end = _eifs_run("error-end", 1.0004)
    (data,) = h.frames(1, "DATA")
    later = h.frames(2)[0].t_end + HOP / C  # 2's frame keeps 1's medium busy 20 us longer
    assert later == pytest.approx(error_end + 20e-6, abs=1e-12)
    assert data.t_start == pytest.approx(error_end + EIFS, abs=1e-12)
    assert error_end == pytest.approx(NS3_EIFS_NS["rx_error"] * 1e-9, abs=1.5e-6)
    assert data.t_start == pytest.approx(NS3_EIFS_NS["data_handed_400us"] * 1e-9, abs=1.5e-6)
    # by default (the standard) the EIFS runs from the medium's idle instant: 20 us later
    h, _ = _eifs_run("idle", 1.0004)
    assert h.frames(1, "DATA")[0].t_start == pytest.approx(later + EIFS, abs=1e-12)


def test_an_eifs_long_past_leaves_difs_after_the_arrival() -> None:
    # ns-3: the frame handed at 1.0009 s goes at 1.000950 s
    for eifs_start in ("error-end", "idle"):
        h, _ = _eifs_run(eifs_start, 1.0009)
        assert h.frames(1, "DATA")[0].t_start == pytest.approx(1.0009 + DIFS, abs=1e-12)


def test_by_default_the_relay_draws_a_backoff_and_acks_at_1_mbps() -> None:
    # a seed whose first backoff draw is not 0, so that the backoff shows
    seed = next(s for s in range(1, 100) if np.random.default_rng(s).spawn(1)[0].integers(32))
    h = _chain({"propagation_delay": True}, seed)
    (first,) = h.frames(0, "DATA")
    (ack,) = h.frames(1, "ACK")
    (relayed,) = h.frames(1, "DATA")
    assert first.t_start == 1.0  # idle for DIFS already: at once
    assert ack.t_end - ack.t_start == pytest.approx(ACK_AIR, abs=1e-12)
    # the relay's medium had been idle for less than DIFS: the run's first draw
    (k,) = h.backoff_draws([31])
    assert k > 0
    assert relayed.t_start == pytest.approx(ack.t_end + DIFS + k * SLOT, abs=1e-12)


def test_with_defer_a_broadcast_on_an_idle_medium_goes_difs_after_its_arrival() -> None:
    # ns-3 3.44 on the chain: a UDP broadcast handed to node 1 at 2.5 s goes at 2.500050 s
    h = Harness([[0, 0], [HOP, 0]], link={"dcf": NS3})
    h.send_at(2.5, 1, BROADCAST, 100)
    h.run(3.0)
    (bcast,) = h.frames(1)
    assert bcast.t_start == pytest.approx(2.5 + DIFS, abs=1e-12)
    assert bcast.t_start == pytest.approx(2_500_050_000 * 1e-9, abs=1e-12)


def test_with_defer_a_frame_that_finds_the_medium_busy_still_draws_a_backoff() -> None:
    h = Harness([[0, 0], [100, 0], [100, 100]], link={"dcf": {"arrival_access": "defer"}})
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(100e-6, 1, 2)  # during 0's broadcast
    h.run(0.1)
    (k,) = h.backoff_draws([31])
    (bcast,) = h.frames(0)
    assert h.frames(1, "DATA")[0].t_start == pytest.approx(bcast.t_end + DIFS + k * SLOT, abs=1e-12)


def test_the_response_rate_is_capped_by_the_rate_of_the_frame_answered() -> None:
    # DATA at 2 Mb/s: its ACK at 2 Mb/s, not 11; the DATA's Duration (NAV) covers that ACK
    h = Harness(
        [[0, 0], [100, 0], [-100, 0]],
        link={"dcf": {"response_rate_bps": 11e6, "data_rate_bps": 2e6}},
    )
    h.send_at(0.0, 0, 1)
    h.run(0.1)
    (data,) = h.frames(0, "DATA")
    (ack,) = h.frames(1, "ACK")
    assert data.t_end - data.t_start == pytest.approx(data_air(IP_512, 2e6), abs=1e-12)
    assert ack.t_end - ack.t_start == pytest.approx(PLCP + 14 * 8 / 2e6, abs=1e-12)
    assert h.mac.nav_until[2] == pytest.approx(data.t_end + SIFS + PLCP + 14 * 8 / 2e6)


def test_a_cts_answers_an_rts_at_the_rts_rate() -> None:
    h = Harness(
        [[0, 0], [100, 0]],
        link={"dcf": {"response_rate_bps": 11e6, "rts_threshold_bytes": 100}},
    )
    h.send_at(0.0, 0, 1)
    h.run(0.1)
    (cts,) = h.frames(1, "CTS")
    (ack,) = h.frames(1, "ACK")
    assert cts.t_end - cts.t_start == pytest.approx(PLCP + 14 * 8 / 1e6, abs=1e-12)
    assert ack.t_end - ack.t_start == pytest.approx(ACK_11, abs=1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [("response_rate_bps", 3e6), ("arrival_access", "later"), ("eifs_start", "now")],
)
def test_bad_values_name_the_field(field: str, value) -> None:
    with pytest.raises(InputError) as err:
        config_from_dict({"nodes": 2, "link": {"mac": "dcf", "dcf": {field: value}}})
    assert field in str(err.value)
