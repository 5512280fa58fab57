"""A small deterministic discrete-event kernel.

The kernel knows nothing about radios, routing or traffic: it keeps a binary heap of
scheduled entries ``(time_s, seq, callback, arg)`` and calls ``callback(arg)`` in time order.
:meth:`Kernel.schedule` hands out the entry as an opaque :class:`Handle` whose only
operation is :meth:`Handle.cancel` (as SimPy's event objects); nothing outside this module
reads or writes heap entries. ``seq``
comes from a monotone counter, so events scheduled for the same time run in the order they
were scheduled (FIFO tie-breaking, as SimPy's ``(time, priority, event_id)`` key does). The
clock is simulated time only; nothing reads the wall clock.

Cancellation is lazy: :meth:`Handle.cancel` blanks the entry's callback and the entry is
discarded when it reaches the top of the heap (cheaper than removing it from the middle of
the heap). Cancelled entries are not counted as processed events.

Why not SimPy: ``benchmarks/bench_kernel.py`` runs the same workload (timer chains with
random delays) on SimPy's ``Environment.timeout`` + callbacks and on this kernel; this one
is 1.3-1.5x faster per event (docs/measured.json, ``kernel.vs_simpy_*``), and the simulator needs no
process/generator semantics, only callbacks.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import Any

_heappush = heapq.heappush  # (a module global: one lookup fewer per scheduled event)


class Handle(list):
    """A scheduled callback, returned by :meth:`Kernel.schedule`; :meth:`cancel` it.

    It is the heap entry itself (a list ``[time_s, seq, callback, arg]``, so that heap order
    is the C-level list comparison of ``(time_s, seq)``); only this module reads its items.
    """

    __slots__ = ()

    def cancel(self) -> None:
        """Cancel the callback (no-op if it already ran or was cancelled)."""
        self[2] = None
        self[3] = None

    @property
    def time_s(self) -> float:
        """When the callback runs (or would have run), simulated seconds."""
        return self[0]

    @property
    def cancelled(self) -> bool:
        """True once :meth:`cancel` was called."""
        return self[2] is None


class Kernel:
    """Heap scheduler with FIFO tie-breaking and lazy cancellation.

    ``now`` is the simulated time in seconds of the event being processed (0 before
    :meth:`run`). Scheduling in the past is a programming error and raises ``ValueError``.
    """

    __slots__ = ("now", "events_processed", "_heap", "_seq", "_until")

    def __init__(self) -> None:
        self.now = 0.0
        self.events_processed = 0
        self._heap: list[Handle] = []
        self._seq = 0
        self._until = math.inf  # the horizon of the run in progress

    def schedule(self, at_s: float, callback: Callable[[Any], None], arg: Any = None) -> Handle:
        """Call ``callback(arg)`` at absolute simulated time ``at_s``; the returned
        :class:`Handle` cancels it."""
        if at_s < self.now:
            raise ValueError(f"cannot schedule at {at_s} s, before now ({self.now} s)")
        seq = self._seq = self._seq + 1
        entry = Handle((at_s, seq, callback, arg))
        _heappush(self._heap, entry)
        return entry

    def reschedule(self, handle: Handle, at_s: float) -> Handle:
        """Run the callback of ``handle``, which has just run (it is no longer on the heap),
        once more at ``at_s`` with the same argument; returns ``handle``.

        Ordered exactly as ``schedule(at_s, callback, arg)`` called now would be (the next
        ``seq``), without building a new entry: a timer that finds its work not yet due and
        re-arms itself (the routers' neighbour-expiry timers, most of their timer events)
        reuses its entry. Only the owner of a handle that is running calls this.
        """
        if at_s < self.now:
            raise ValueError(f"cannot schedule at {at_s} s, before now ({self.now} s)")
        if handle[2] is None:
            raise ValueError("cannot reschedule a cancelled handle")
        seq = self._seq = self._seq + 1
        handle[0] = at_s
        handle[1] = seq
        _heappush(self._heap, handle)
        return handle

    def stamp(self) -> int:
        """Reserve a place in the order of same-time entries: work that
        :meth:`schedule_stamped` or :meth:`advance` later puts at some instant with this
        stamp runs there before every entry scheduled after this call (and after those
        scheduled before it), as if it had been scheduled now."""
        seq = self._seq = self._seq + 1
        return seq

    def schedule_stamped(
        self, at_s: float, stamp: int, callback: Callable[[Any], None], arg: Any = None
    ) -> Handle:
        """:meth:`schedule`, ordered among entries at ``at_s`` by ``stamp`` (from
        :meth:`stamp`; at most one pending entry per stamp)."""
        if at_s < self.now:
            raise ValueError(f"cannot schedule at {at_s} s, before now ({self.now} s)")
        entry = Handle((at_s, stamp, callback, arg))
        _heappush(self._heap, entry)
        return entry

    def advance(self, at_s: float, stamp: int) -> bool:
        """Move the clock to ``at_s`` from inside the running callback, as if an entry
        ``(at_s, stamp)`` (:meth:`schedule_stamped`) were the next on the heap; True if it
        did.

        It does so only when no entry (cancelled ones included) comes before that one and
        ``at_s`` is within the horizon of :meth:`run`: then nothing happens between
        ``now`` and ``at_s``, and the work the caller does after the call is what that entry
        would do. Otherwise the clock stays and the caller schedules the work there. (A
        caller with many instants a few ns apart, the ``dcf`` MAC's per-receiver
        propagation delays, saves one heap entry per instant.)
        """
        if at_s < self.now:
            raise ValueError(f"cannot advance to {at_s} s, before now ({self.now} s)")
        if at_s > self._until:
            return False
        heap = self._heap
        if heap:
            first = heap[0]
            t = first[0]
            if t < at_s or (t == at_s and first[1] < stamp):
                return False
        self.now = at_s
        return True

    def run(self, until_s: float = math.inf) -> None:
        """Process events in (time, insertion) order while their time is <= ``until_s``.

        On return ``now`` is ``until_s`` when the horizon was reached (finite horizon), or
        the time of the last event processed.
        """
        heap = self._heap
        pop = heapq.heappop
        processed = self.events_processed
        self._until = until_s
        while heap:
            entry = pop(heap)  # (one pop, not a peek then a pop: the horizon comes once)
            t, _, callback, arg = entry
            if t > until_s:
                heapq.heappush(heap, entry)  # the same entry back: order and seq unchanged
                break
            if callback is None:
                continue
            self.now = t
            processed += 1
            callback(arg)
        self.events_processed = processed
        if math.isfinite(until_s) and (not heap or heap[0][0] > until_s):
            self.now = max(self.now, until_s)
