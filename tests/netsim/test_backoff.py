"""BackoffDraws yields exactly what Generator.integers(0, high + 1) yields, draw by draw."""

import numpy as np
import pytest

from ugvnet.netsim.mac.backoff import BackoffDraws


def _both(seed: int, highs: list[int]) -> tuple[list[int], list[int]]:
    ours = BackoffDraws(np.random.default_rng(seed))
    ref = np.random.default_rng(seed)
    return [ours.draw(h) for h in highs], [int(ref.integers(0, h + 1)) for h in highs]


def test_contention_windows_give_the_generators_own_values() -> None:
    rng = np.random.default_rng(0)
    highs = rng.choice([1, 7, 15, 31, 63, 127, 255, 511, 1023], size=5000).tolist()
    got, want = _both(11, highs)
    assert got == want
    assert set(got) - set(range(1024)) == set()


def test_rejections_and_zero_bounds_keep_the_same_stream() -> None:
    # spans just above 2**31 reject about half of the words: the retry loop is exercised
    rng = np.random.default_rng(1)
    highs = rng.choice([0, 1, 2**31, 2**31 + 12345, 3 * 2**30, 2**32 - 1], size=3000).tolist()
    got, want = _both(12, highs)
    assert got == want


def test_bounds_beyond_32_bits_interleave_with_small_ones() -> None:
    # a wide draw takes a whole 64-bit output and leaves a held 32-bit half in place
    rng = np.random.default_rng(2)
    highs = rng.choice([5, 1023, 2**32, 2**40 + 7, 2**62 + 2**61, 2**63 - 1], size=3000).tolist()
    got, want = _both(13, highs)
    assert got == want


@pytest.mark.parametrize("bitgen", [np.random.MT19937, np.random.Philox, np.random.SFC64])
def test_other_bit_generators_are_served_by_the_generator(bitgen) -> None:
    highs = [31, 63, 1023, 0, 2**33] * 50
    ours = BackoffDraws(np.random.Generator(bitgen(5)))
    ref = np.random.Generator(bitgen(5))
    assert [ours.draw(h) for h in highs] == [int(ref.integers(0, h + 1)) for h in highs]
