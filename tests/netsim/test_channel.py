import math

import numpy as np
import pytest

from ugvnet.netsim.channel import RicianChannel, UnitDiskChannel


def friis_dbm(tx_dbm: float, f_hz: float, d_m: float, n: float, d0: float = 1.0) -> float:
    """Independent log-distance formula: free space to d0, then exponent n."""
    lam = 299_792_458.0 / f_hz
    fspl_d0 = 20 * math.log10(4 * math.pi * d0 / lam)
    return tx_dbm - fspl_d0 - 10 * n * math.log10(d_m / d0)


def test_threshold_is_the_fade_free_power_at_the_range() -> None:
    ch = RicianChannel(250.0, k_factor=6.0, path_loss_exponent=3.0, tx_power_dbm=20.0)
    assert ch.threshold_dbm == pytest.approx(friis_dbm(20.0, 2.412e9, 250.0, 3.0), abs=1e-9)
    assert ch.reference_loss_db == pytest.approx(40.095, abs=1e-3)  # 1 m at 2.412 GHz


def test_large_k_approaches_the_unit_disk() -> None:
    rng = np.random.default_rng(3)
    ch = RicianChannel(250.0, k_factor=1e6, path_loss_exponent=3.0)
    d = np.concatenate([np.linspace(1, 245, 500), np.linspace(255, 400, 500)])
    got = ch.receive_mask(d, rng)
    np.testing.assert_array_equal(got, UnitDiskChannel(250.0).receive_mask(d, rng))
    assert ch.candidate_radius_m < 252.0


def test_rayleigh_reception_probability_matches_closed_form() -> None:
    # K = 0: g ~ Exp(1), so P(receive at d) = P(g >= (d/R)^n) = exp(-(d/R)^n)
    rng = np.random.default_rng(7)
    ch = RicianChannel(250.0, k_factor=0.0, path_loss_exponent=3.0)
    for d in (100.0, 250.0, 350.0):
        hits = ch.receive_mask(np.full(200_000, d), rng).mean()
        assert hits == pytest.approx(math.exp(-((d / 250.0) ** 3)), abs=0.005)
    # the candidate radius is where P(g > g_max) = 1e-6: g_max = ln(1e6) for Exp(1)
    assert ch.gain_max == pytest.approx(math.log(1e6), rel=1e-6)
    assert ch.candidate_radius_m == pytest.approx(250.0 * math.log(1e6) ** (1 / 3), rel=1e-6)


def test_rician_gain_has_unit_mean_and_the_k_factor() -> None:
    rng = np.random.default_rng(11)
    k = 4.0
    ch = RicianChannel(250.0, k_factor=k, path_loss_exponent=3.0)
    g = ch.fading_gain(rng, 400_000)
    assert g.mean() == pytest.approx(1.0, abs=0.01)
    # Var(|h|^2) for Rician with unit mean: (2K + 1) / (K + 1)^2
    assert g.var() == pytest.approx((2 * k + 1) / (k + 1) ** 2, rel=0.03)


def test_unit_disk_boundary_is_inclusive() -> None:
    ch = UnitDiskChannel(250.0)
    got = ch.receive_mask(np.array([249.999, 250.0, 250.001]), np.random.default_rng(0))
    assert got.tolist() == [True, True, False]


def test_rician_gain_draws_real_parts_then_imaginary_parts_from_the_stream() -> None:
    # the PHY and the campaign's results depend on this order: |h|^2 with
    # h = sqrt(K/(K+1)) + sqrt(1/(2(K+1))) (x + i y), x the first `size` normals drawn
    k, size = 6.0, 37
    ch = RicianChannel(250.0, k_factor=k, path_loss_exponent=3.0)
    ref = np.random.default_rng(3)
    x = ref.standard_normal(size)
    y = ref.standard_normal(size)
    h = math.sqrt(k / (k + 1)) + math.sqrt(1 / (2 * (k + 1))) * (x + 1j * y)
    rng = np.random.default_rng(3)
    g = ch.fading_gain(rng, size)
    np.testing.assert_allclose(g, np.abs(h) ** 2, rtol=1e-12)
    assert rng.standard_normal() == ref.standard_normal()  # the same draws consumed
