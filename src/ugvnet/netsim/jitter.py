"""Broadcast jitter in whole steps (opt-in ``link.jitter_step_s``), as ns-3 3.44's AODV.

ns-3's ``aodv::RoutingProtocol`` delays each RREQ it sends or forwards, each Hello and each
broadcast RERR by ``MilliSeconds(m_uniformRandomVariable->GetInteger(0, 10))``: a whole
number of milliseconds, 0 to 10 inclusive (11 values). Two neighbours that received the
same RREQ therefore often rebroadcast it in the same millisecond, microseconds apart (the
propagation delay), where a continuous draw almost never does: under DCF both find the
medium idle and transmit together. :class:`SteppedJitterSource` reproduces that; the
default :class:`~ugvnet.netsim.node.JitterSource` draws ``U(0, jitter_max_s)`` (RFC 5148).
"""

from __future__ import annotations

import math

import numpy as np

from ugvnet.netsim.node import JitterSource


class SteppedJitterSource(JitterSource):
    """Delays ``k * step_s`` with ``k`` uniform over ``0 .. floor(max_s / step_s)``
    inclusive (seconds), drawn in blocks from one generator like :class:`JitterSource`."""

    __slots__ = ("_step_s", "_steps")

    def __init__(
        self, rng: np.random.Generator, max_s: float, step_s: float, block: int = 4096
    ) -> None:
        if not 0 < step_s <= max_s:
            raise ValueError(f"step_s {step_s} must be in (0, max_s = {max_s}]")
        super().__init__(rng, max_s, block)
        self._step_s = step_s
        # the tolerance keeps 0.010 / 0.001 (9.999999999999998 in floats) at 10 steps
        self._steps = math.floor(max_s / step_s + 1e-9)

    def draw(self) -> float:
        """The next delay in seconds, a whole multiple of ``step_s``."""
        if self._i >= len(self._buf):
            k = self._rng.integers(0, self._steps + 1, self._block)
            self._buf = (k * self._step_s).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v
