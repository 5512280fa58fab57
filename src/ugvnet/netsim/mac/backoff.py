"""Backoff draws: the integers ``Generator.integers(0, high + 1)`` would give, one at a time,
without its per-call cost (shared by the MACs that draw backoff slots).

A MAC draws one backoff per channel access: tens of thousands of scalar draws per run, and
``Generator.integers`` costs about 2.7 us per scalar call, mostly argument handling. On a
:class:`numpy.random.PCG64` generator (what :func:`numpy.random.default_rng` and the
simulator use) :class:`BackoffDraws` takes the generator's raw 64-bit outputs in blocks and
applies the same algorithm in Python: each output is two 32-bit words, low half first (the
way PCG64 serves 32-bit requests, keeping the high half for the next one); a bound up to
``2**32 - 1`` takes 32-bit words with Lemire's multiply-and-reject method (accept
``(word * span) mod 2**32 >= 2**32 mod span``, return ``(word * span) >> 32``,
``span = high + 1``); a larger bound takes a whole 64-bit output the same way with 64-bit
words, leaving a held 32-bit half for the next small draw; ``high = 0`` consumes nothing.
The values are those ``Generator.integers(0, high + 1)`` returns in the same order
(``tests/netsim/test_backoff.py`` compares long mixed sequences, rejections included).

The generator must be used for these draws only: its state runs ahead of the draws by up
to one block. Any other bit generator is served by ``Generator.integers`` itself.
"""

from __future__ import annotations

import numpy as np

_MASK32 = 0xFFFF_FFFF
_MASK64 = 0xFFFF_FFFF_FFFF_FFFF
#: Raw 64-bit outputs fetched at once.
_BLOCK = 256


class BackoffDraws:
    """Uniform integers ``U{0..high}`` from ``rng`` (module docstring)."""

    __slots__ = ("_rng", "_bitgen", "_words", "_pos", "_align", "draw")

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._bitgen = rng.bit_generator
        # the 32-bit words of the raw outputs fetched so far, each output low half first;
        # outputs start at indices of parity ``_align`` (the rest are held high halves)
        self._words: list[int] = []
        self._pos = 0
        self._align = 0
        # only PCG64's way of serving 32-bit words is reproduced here
        self.draw = self._draw_pcg64 if type(self._bitgen) is np.random.PCG64 else self._draw_any

    def _draw_any(self, high: int) -> int:
        return int(self._rng.integers(0, high + 1))

    def _fetch(self) -> None:
        """Append one block of raw outputs, split into words, to the words not yet used."""
        raw = self._bitgen.random_raw(_BLOCK)
        words = np.empty(2 * _BLOCK, dtype=np.uint64)
        words[0::2] = raw & np.uint64(_MASK32)
        words[1::2] = raw >> np.uint64(32)
        rest = self._words[self._pos :]
        self._align = len(rest) % 2
        self._words = rest + words.tolist()
        self._pos = 0

    def _draw_pcg64(self, high: int) -> int:
        """One integer ``U{0..high}``, ``0 <= high < 2**63``."""
        if high == 0:
            return 0
        span = high + 1
        if high > _MASK32:
            return self._draw_wide(span)
        while True:
            pos = self._pos
            if pos == len(self._words):
                self._fetch()
                pos = 0
            self._pos = pos + 1
            m = self._words[pos] * span
            low = m & _MASK32
            # 2**32 mod span < span: the modulo is needed only in the rare low case
            if low >= span or low >= (1 << 32) % span:
                return m >> 32

    def _draw_wide(self, span: int) -> int:
        """One integer ``U{0..span - 1}`` for ``span > 2**32``, from whole 64-bit outputs:
        a held high half stays the next word."""
        threshold = (1 << 64) % span
        while True:
            if len(self._words) - self._pos < 3:
                self._fetch()
            pos, words = self._pos, self._words
            if (pos - self._align) % 2 == 0:  # no half held: the next output is here
                word = words[pos] | words[pos + 1] << 32
                self._pos = pos + 2
            else:  # words[pos] is held: take the output after it out of the list
                word = words[pos + 1] | words[pos + 2] << 32
                del words[pos + 1 : pos + 3]
            m = word * span
            if m & _MASK64 >= threshold:
                return m >> 64
