"""The preamble detection window of the interference PHY (``phy.preamble_window_s``):
ns-3's rule (``PhyEntity::EndPreambleDetectionPeriod``) is that a receiver decides 4 us
after a frame arrives, for the strongest frame that arrived meanwhile, by that frame's
SINR against all of them; a failed detection is no reception, so it leaves no EIFS.
Times follow IEEE 802.11-2016 §10.3 (dcfharness); powers the path loss of test_dcf."""

import pytest

from ugvnet.netsim.config import PhyConfig
from ugvnet.routing.base import BROADCAST

from .dcfharness import DIFS, EIFS, SLOT, Harness

WINDOW = 4e-6  # ns-3's PreambleDetectionDuration
# Rician channel with K = 1e8: fading negligible, P(d) = -82 dBm - 30 log10(d / 250 m)
QUIET = {"model": "rician", "k_factor": 1e8, "path_loss_exponent": 3.0}


def _same_slot(window_s: float):
    # 0 and 2 (400 m apart, hidden from each other) broadcast at the same instant; 1, 200 m
    # from both, hears them equally strong (SINR 0 dB < the 4 dB of preamble detection);
    # 1 gets a frame to send to 3 while they are on the air
    h = Harness(
        [[0, 0], [200, 0], [400, 0], [200, 200]],
        link={"dcf": {"basic_rate_bps": 11e6}, "phy": {"preamble_window_s": window_s}},
    )
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(0.0, 2, BROADCAST, 100)
    h.send_at(50e-6, 1, 3)
    h.run(0.1)
    (k,) = h.backoff_draws([31])
    wait = h.frames(1, "DATA")[0].t_start - h.frames(0)[0].t_end
    return h, wait, k


def test_frames_colliding_in_one_slot_leave_no_reception_and_no_eifs() -> None:
    h, wait, k = _same_slot(WINDOW)
    pair = {h.frames(0)[0].serial, h.frames(2)[0].serial}
    at_1 = [s for node, s in h.decoded + h.errored if node == 1 and s in pair]
    assert at_1 == []  # neither preamble detected: nothing decoded, nothing in error
    assert wait == pytest.approx(DIFS + k * SLOT, abs=1e-12)


def test_without_the_window_the_first_frame_is_locked_and_ends_in_error() -> None:
    h, wait, k = _same_slot(0.0)
    assert (1, h.frames(0)[0].serial) in h.errored
    assert wait == pytest.approx(EIFS + k * SLOT, abs=1e-12)


def _weak_then_strong(gap_s: float, window_s: float) -> tuple[bool, bool]:
    # 0 (240 m from 1: -81.5 dBm there) broadcasts; 2 (30 m from 1: -54.4 dBm, 27.1 dB
    # stronger; 270 m from 0, so it cannot sense 0) broadcasts gap_s later
    h = Harness(
        [[-240, 0], [0, 0], [30, 0]],
        link={"phy": {"preamble_window_s": window_s}},
        channel=QUIET,
    )
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(gap_s, 2, BROADCAST, 100)
    h.run(0.1)
    weak, strong = h.frames(0)[0], h.frames(2)[0]
    assert strong.t_start == pytest.approx(gap_s)
    got = {s for node, s in h.decoded if node == 1}
    return weak.serial in got, strong.serial in got


def test_a_stronger_frame_within_the_window_is_the_one_received() -> None:
    assert _weak_then_strong(2e-6, WINDOW) == (False, True)


def test_a_stronger_frame_after_the_window_only_corrupts_the_locked_one() -> None:
    # no frame-capture model: as without the window
    assert _weak_then_strong(10e-6, WINDOW) == (False, False)
    assert _weak_then_strong(2e-6, 0.0) == (False, False)


def test_a_weaker_frame_within_the_window_leaves_a_still_detectable_lock() -> None:
    # the strong frame first: its SINR against the weak one is 27 dB, above 4 dB
    h = Harness(
        [[30, 0], [0, 0], [-240, 0]],
        link={"phy": {"preamble_window_s": WINDOW}},
        channel=QUIET,
    )
    h.send_at(0.0, 0, BROADCAST, 100)
    h.send_at(2e-6, 2, BROADCAST, 100)
    h.run(0.1)
    got = {s for node, s in h.decoded if node == 1}
    assert got == {h.frames(0)[0].serial}


def test_the_window_is_bounded_by_the_plcp_preamble() -> None:
    with pytest.raises(ValueError, match="preamble_window_s"):
        PhyConfig(preamble_window_s=-1e-6)
    with pytest.raises(ValueError, match="preamble_window_s"):
        PhyConfig(preamble_window_s=200e-6)
