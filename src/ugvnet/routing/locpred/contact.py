r"""Contact time between a node and its neighbours, counted in Hello samples (paper Eq. 7-8).

One *sample* is one HELLO_INTERVAL. For neighbour v of node u the Hello counter of sample k is

.. math::  c_H(k) = \begin{cases} 1 & \text{a Hello from } v \text{ was heard in sample } k \\
                                   0 & \text{otherwise} \end{cases}                  \quad (7)

and the contact time accumulates it from the first sample in range, k_in (Eq. 8):

.. math::  c_{uv}(k) = c_{uv}(k-1) + c_H(k), \qquad c_{uv}(k) = 0 \text{ for } k < k_{in}.

After k_out no Hello arrives and c_uv(k) stays flat (Fig. 2). Once ``expiry_samples``
consecutive samples pass without a Hello (the paper waits two) the neighbour expires: its
entry is removed, every route through it must go too (the router does that), and a later
re-entry starts again from zero with a new k_in.

Several Hellos heard in one sample count once, so c_uv(k) <= k - k_in + 1 always holds.
The class is sample-based and clock-free; :func:`sample_of` maps a time to its sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ugvnet.errors import require

#: Samples are computed with this slack so that a Hello sent exactly on a sample boundary
#: (t = k * HELLO_INTERVAL, up to float rounding) lands in sample k, not k - 1.
_BOUNDARY_SLACK = 1e-9


def sample_of(time_s: float, hello_interval_s: float) -> int:
    """The Hello sample that contains ``time_s``: ``floor(time_s / hello_interval_s)``."""
    return int(math.floor(time_s / hello_interval_s + _BOUNDARY_SLACK))


def sample_start(k: int, hello_interval_s: float) -> float:
    """The earliest time (s) that :func:`sample_of` puts in sample ``k`` or later.

    ``sample_of`` is non-decreasing in time (division, addition and floor all are), so
    ``sample_start(k) <= t < sample_start(k + 1)`` holds exactly when ``sample_of(t) == k``:
    a caller may keep that window and skip the division for times inside it. The estimate
    ``(k - slack) * interval`` is within a few ulps of the boundary; stepping by one ulp
    finds it exactly.
    """
    t = (k - _BOUNDARY_SLACK) * hello_interval_s
    while sample_of(t, hello_interval_s) >= k:
        t = math.nextafter(t, -math.inf)
    while sample_of(t, hello_interval_s) < k:
        t = math.nextafter(t, math.inf)
    return t


# (k, hello_interval_s, window) of the last sample_window call
_last_window: tuple[int, float, tuple[float, float]] = (0, math.nan, (math.inf, -math.inf))


def sample_window(k: int, hello_interval_s: float) -> tuple[float, float]:
    """``(sample_start(k), sample_start(k + 1))``: the times ``t`` with
    ``sample_of(t) == k`` are exactly ``lo <= t < hi``.

    The last answer is remembered (a pure function's memo, shared by every caller): the
    nodes of a run enter each sample one after the other and all ask for the same window.
    """
    global _last_window
    last_k, last_interval, window = _last_window
    if last_k == k and last_interval == hello_interval_s:
        return window
    window = (sample_start(k, hello_interval_s), sample_start(k + 1, hello_interval_s))
    _last_window = (k, hello_interval_s, window)
    return window


@dataclass(slots=True)
class Contact:
    """Contact record of one neighbour.

    ``k_in``: first sample of the current contact; ``last_heard``: last sample with a Hello;
    ``count``: c_uv, the number of samples with a Hello since k_in.
    """

    k_in: int
    last_heard: int
    count: int


class ContactTable:
    """Per-neighbour contact times of one node (Eq. 8, Fig. 2).

    Parameters
    ----------
    expiry_samples:
        Number of consecutive silent samples after which a neighbour expires (paper: 2).

    Usage: call :meth:`heard` for every Hello (or other message that proves the link) with
    the sample it arrived in, and :meth:`expire` at each sample boundary; it returns the
    neighbours that have just expired so that the router can drop the routes through them.
    """

    def __init__(self, expiry_samples: int = 2) -> None:
        require(
            isinstance(expiry_samples, int) and expiry_samples >= 1,
            "expiry_samples",
            expiry_samples,
            "an integer >= 1",
        )
        self.expiry_samples = expiry_samples
        self._contacts: dict[int, Contact] = {}

    # ------------------------------------------------------------------ updates
    def heard(self, neighbour: int, sample: int) -> int:
        """Record a Hello from ``neighbour`` in ``sample``; return the new contact time.

        A neighbour that is unknown (never heard, or expired) starts a new contact with
        k_in = ``sample`` and c = 1. A Hello in a sample already counted changes nothing.
        """
        c = self._contacts.get(neighbour)
        if c is not None:
            last = c.last_heard
            if sample - last <= self.expiry_samples:
                if sample > last:
                    c.count += 1
                    c.last_heard = sample
                return c.count
            # Silent long enough to have expired even if expire() was not called in between.
        self._contacts[neighbour] = Contact(sample, sample, 1)  # k_in, last_heard, count
        return 1

    def _silent(self, sample: int) -> list[int]:
        # sample - 1 - last_heard >= expiry_samples, with the bound computed once (integers)
        latest = sample - 1 - self.expiry_samples
        gone = [v for v, c in self._contacts.items() if c.last_heard <= latest]
        gone.sort()  # (a list comprehension and sort: every node, every sample)
        return gone

    def expire(self, sample: int) -> list[int]:
        """Remove neighbours silent for ``expiry_samples`` complete samples before ``sample``.

        Call at the start of ``sample`` (samples up to ``sample - 1`` are complete). A
        neighbour last heard in sample h has been silent in samples h+1 .. sample-1, i.e.
        ``sample - 1 - h`` samples. Returns the expired neighbours in ascending order.
        """
        gone = self._silent(sample)
        for v in gone:
            del self._contacts[v]
        return gone

    def expire_records(self, sample: int) -> list[Contact]:
        """Like :meth:`expire`, but return the removed records (their final c_uv)."""
        return [self._contacts.pop(v) for v in self._silent(sample)]

    def remove(self, neighbour: int) -> bool:
        """Forget ``neighbour`` at once (e.g. link-layer feedback); True if it was known."""
        return self._contacts.pop(neighbour, None) is not None

    # ------------------------------------------------------------------ queries
    def contact(self, neighbour: int) -> int:
        """c_uv: contact time of ``neighbour`` in samples (0 if not a current neighbour)."""
        c = self._contacts.get(neighbour)
        return 0 if c is None else c.count

    def record(self, neighbour: int) -> Contact | None:
        """The full contact record, or None."""
        return self._contacts.get(neighbour)

    def neighbours(self) -> list[int]:
        """Current (not yet expired) neighbours in ascending address order."""
        return sorted(self._contacts)

    def __contains__(self, neighbour: object) -> bool:
        return neighbour in self._contacts

    def __len__(self) -> int:
        return len(self._contacts)

    def ranked(self, exclude: set[int] | frozenset[int] = frozenset()) -> list[int]:
        """Current neighbours by decreasing contact time; ties by ascending address.

        ``exclude`` removes candidates (the loop guard: previous hop, visited nodes).
        """
        return sorted(
            (v for v in self._contacts if v not in exclude),
            key=lambda v: (-self._contacts[v].count, v),
        )
