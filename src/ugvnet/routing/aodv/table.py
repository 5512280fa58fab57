"""AODV state tables: routes (§2, §6.2), neighbours (§6.9) and the RREQ duplicate cache.

Sequence numbers are 32-bit unsigned values compared with signed 32-bit arithmetic, so
that comparison survives wrap-around (§6.1). Times are absolute simulation seconds.
Expiry is evaluated lazily against the ``now`` passed in, so the tables need no timers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

_MOD = 1 << 32
_HALF = 1 << 31


# ----------------------------------------------------------------------------- §6.1
def seq_diff(a: int, b: int) -> int:
    """``a - b`` as a signed 32-bit integer (§6.1: comparisons use signed arithmetic)."""
    d = (a - b) % _MOD
    return d - _MOD if d >= _HALF else d


def seq_newer(a: int, b: int) -> bool:
    """Whether sequence number ``a`` is fresher than ``b`` (``a > b`` modulo 2^32)."""
    return seq_diff(a, b) > 0


def seq_max(a: int, b: int) -> int:
    """The fresher of two sequence numbers."""
    return a if seq_diff(a, b) >= 0 else b


def seq_increment(s: int) -> int:
    """``s + 1`` treated as unsigned, so 4294967295 rolls over to 0 (§6.1)."""
    return (s + 1) % _MOD


class RouteState(Enum):
    """A route table entry is valid (usable), invalid (kept for its sequence number until
    DELETE_PERIOD ends) or being repaired (local repair, §6.12: not usable, its discovery
    is running)."""

    VALID = "valid"
    INVALID = "invalid"
    REPAIRING = "repairing"


# Reading an Enum member from its class (RouteState.VALID) goes through a descriptor on
# Python 3.11, about four times a plain class attribute (timeit); the per-reception paths here
# and in the router read these module constants instead (the same objects).
ROUTE_VALID = RouteState.VALID
ROUTE_INVALID = RouteState.INVALID


@dataclass(slots=True)
class RouteEntry:
    """One route table entry (§2): how to reach ``dest``.

    ``lifetime_s`` is the absolute expiry (valid) or deletion (invalid) time.
    ``precursors`` are the neighbours that use this node as next hop towards ``dest``
    (they get our RERR when the route breaks). ``active_until_s`` marks the entry as part
    of an active route (it carried an RREP or data recently), which decides whether
    Hellos are due in the "active-routes" Hello mode.
    """

    dest: int
    dest_seq: int
    valid_seq: bool
    state: RouteState
    hop_count: int
    next_hop: int
    lifetime_s: float
    precursors: set[int] = field(default_factory=set)
    active_until_s: float = float("-inf")

    def is_valid(self, now: float) -> bool:
        """Usable for forwarding at ``now``: marked valid and not expired."""
        return self.state is ROUTE_VALID and self.lifetime_s >= now


def offers_fresher_route(
    entry: RouteEntry | None, seq: int | None, hop_count: int, now: float
) -> bool:
    """The RFC's rule for replacing a route with new information (§6.2, §6.7).

    New information for a destination (``seq`` is ``None`` when the message carries no
    valid sequence number for it) replaces the existing ``entry`` when

    1. there is no entry, or its sequence number is not valid (unknown), or
    2. ``seq`` is fresher than the entry's sequence number, or
    3. the sequence numbers are equal and the entry is not usable (invalid or expired), or
    4. the sequence numbers are equal and ``hop_count`` is smaller than the entry's.

    Information without a sequence number never overrides a known one (§6.2 "the
    sequence number is unknown" case only applies when the entry has none either).
    """
    if entry is None or not entry.valid_seq:
        return True
    if seq is None:
        return False
    d = seq_diff(seq, entry.dest_seq)
    if d > 0:
        return True
    if d < 0:
        return False
    return not entry.is_valid(now) or hop_count < entry.hop_count


def _by_dest(entry: RouteEntry) -> int:
    return entry.dest


class RoutingTable:
    """Route entries by destination.

    Expiry is lazy: looking an entry up at ``now`` turns a valid entry whose lifetime has
    passed into an invalid one kept for DELETE_PERIOD (§6.11), and deletes an invalid
    entry whose DELETE_PERIOD has passed.
    """

    __slots__ = ("_entries", "_delete_period_s")

    def __init__(self, delete_period_s: float) -> None:
        self._entries: dict[int, RouteEntry] = {}
        self._delete_period_s = delete_period_s

    def get(self, dest: int, now: float) -> RouteEntry | None:
        """The entry for ``dest`` (valid or invalid), or None if there is none (any more)."""
        entry = self._entries.get(dest)
        if entry is None or entry.lifetime_s >= now:
            return entry
        if entry.state is ROUTE_VALID:  # expired: keep it invalid for DELETE_PERIOD
            entry.state = ROUTE_INVALID
            entry.lifetime_s += self._delete_period_s
            if entry.lifetime_s >= now:
                return entry
        del self._entries[dest]
        return None

    def valid(self, dest: int, now: float) -> RouteEntry | None:
        """The entry for ``dest`` if it is usable at ``now``, else None."""
        entry = self._entries.get(dest)
        if entry is not None and entry.is_valid(now):
            return entry
        return None

    def put(self, entry: RouteEntry) -> None:
        """Insert or replace the entry for ``entry.dest``."""
        self._entries[entry.dest] = entry

    def hold(self, dest: int, until_s: float, now: float) -> None:
        """Keep an unusable entry for ``dest`` at least until ``until_s`` (§6.4: an entry
        waiting for an RREP is not expunged before now + 2 * NET_TRAVERSAL_TIME)."""
        entry = self.get(dest, now)
        if entry is not None and not entry.is_valid(now):
            entry.lifetime_s = max(entry.lifetime_s, until_s)

    def remove_precursor(self, neighbour: int) -> None:
        """Take ``neighbour`` out of every precursor list (its link is lost)."""
        for entry in self._entries.values():
            if neighbour in entry.precursors:  # most lists are empty: test before discarding
                entry.precursors.discard(neighbour)

    def lose_neighbour(self, neighbour: int, now: float) -> list[RouteEntry]:
        """:meth:`remove_precursor` then :meth:`valid_via` in one pass over the table (a
        neighbour is lost about once per contact, and each pass visits every entry).

        The pass also deletes the entries that :meth:`get` would delete at ``now`` (past
        their DELETE_PERIOD): no query can see them any more, and in a run with Hellos
        from every node they are about 40 % of the table."""
        valid = ROUTE_VALID  # RouteEntry.is_valid, inlined
        delete_period_s = self._delete_period_s
        broken = []
        dead = []
        for dest, entry in self._entries.items():
            life = entry.lifetime_s
            if life < now and (entry.state is not valid or life + delete_period_s < now):
                dead.append(dest)  # exactly get()'s test for deletion
                continue
            if neighbour in entry.precursors:
                entry.precursors.discard(neighbour)
            if entry.next_hop == neighbour and entry.state is valid and life >= now:
                broken.append(entry)
        for dest in dead:
            del self._entries[dest]
        broken.sort(key=_by_dest)
        return broken

    def valid_via(self, next_hop: int, now: float) -> list[RouteEntry]:
        """Usable entries whose next hop is ``next_hop``, sorted by destination."""
        return sorted(
            (e for e in self._entries.values() if e.next_hop == next_hop and e.is_valid(now)),
            key=lambda e: e.dest,
        )

    def any_active(self, now: float) -> bool:
        """Whether some usable entry is marked part of an active route at ``now``."""
        return any(
            e.active_until_s >= now and e.lifetime_s >= now and e.state is ROUTE_VALID
            for e in self._entries.values()
        )

    def entries(self, now: float) -> list[RouteEntry]:
        """Every live entry (valid or invalid) at ``now``, sorted by destination."""
        out = []
        for dest in sorted(self._entries):
            entry = self.get(dest, now)
            if entry is not None:
                out.append(entry)
        return out

    def valid_snapshot(self, now: float) -> list[RouteEntry]:
        """The entries usable at ``now``, sorted by destination, without expiring or deleting
        anything (for observers that must not change the table they read)."""
        valid = ROUTE_VALID  # RouteEntry.is_valid, inlined: observers call this often
        usable = [e for e in self._entries.values() if e.state is valid and e.lifetime_s >= now]
        usable.sort(key=_by_dest)
        return usable

    def peek_valid(self, dest: int, now: float) -> RouteEntry | None:
        """The entry for ``dest`` if usable at ``now``, changing nothing (for observers)."""
        entry = self._entries.get(dest)
        return entry if entry is not None and entry.is_valid(now) else None

    def __len__(self) -> int:
        return len(self._entries)


class NeighbourTable:
    """Neighbours heard recently (§6.9): ``neighbour -> (last_heard_s, expires_s)``.

    A neighbour enters when its Hello arrives; any later packet from it refreshes it; it
    is lost when nothing arrives for the Hello's lifetime (ALLOWED_HELLO_LOSS *
    HELLO_INTERVAL by default).
    """

    __slots__ = ("_last", "_expires")

    def __init__(self) -> None:
        self._last: dict[int, float] = {}
        self._expires: dict[int, float] = {}

    def heard(self, neighbour: int, now: float, lifetime_s: float) -> None:
        """Record a Hello (or other packet) from ``neighbour`` valid for ``lifetime_s``."""
        self._last[neighbour] = now
        self._expires[neighbour] = max(self._expires.get(neighbour, now), now + lifetime_s)

    def hello(self, neighbour: int, now: float, lifetime_s: float, refresh_s: float) -> bool:
        """Record a Hello valid for ``lifetime_s``; True if ``neighbour`` is new.

        A known neighbour is also refreshed for ``refresh_s`` as by any packet
        (:meth:`refresh`): one update with the later of the two expiries, since
        ``max(now + a, now + b) == now + max(a, b)``."""
        last = self._last
        known = neighbour in last
        last[neighbour] = now
        expires = self._expires
        if known:
            until = now + (refresh_s if refresh_s >= lifetime_s else lifetime_s)
            if until > expires[neighbour]:
                expires[neighbour] = until
        else:
            expires[neighbour] = max(now, now + lifetime_s)
        return not known

    def refresh(self, neighbour: int, now: float, lifetime_s: float) -> bool:
        """Like :meth:`heard`, but only for a neighbour already known; True if known."""
        last = self._last
        if neighbour not in last:
            return False
        last[neighbour] = now  # heard(), inlined: every control packet refreshes its sender
        until = now + lifetime_s
        expires = self._expires
        if until > expires[neighbour]:
            expires[neighbour] = until
        return True

    def expires_at(self, neighbour: int) -> float | None:
        """When ``neighbour`` is lost unless heard again (None if unknown)."""
        return self._expires.get(neighbour)

    def remove(self, neighbour: int) -> None:
        """Forget ``neighbour`` (its link is lost)."""
        self._last.pop(neighbour, None)
        self._expires.pop(neighbour, None)

    def __contains__(self, neighbour: object) -> bool:
        return neighbour in self._last

    def current(self, now: float) -> dict[int, float]:
        """Neighbours not yet expired at ``now`` -> the time each was last heard."""
        return {n: t for n, t in sorted(self._last.items()) if self._expires[n] >= now}


class RreqCache:
    """(originator, RREQ ID) pairs seen in the last PATH_DISCOVERY_TIME (§6.5)."""

    __slots__ = ("_seen", "_keep_s", "_prune_at")

    def __init__(self, keep_s: float) -> None:
        self._seen: dict[tuple[int, int], float] = {}
        self._keep_s = keep_s
        self._prune_at = 256

    def seen(self, orig: int, rreq_id: int, now: float) -> bool:
        """Whether this RREQ was already recorded and has not expired."""
        t = self._seen.get((orig, rreq_id))
        return t is not None and t >= now

    def add(self, orig: int, rreq_id: int, now: float) -> None:
        """Record an RREQ until ``now + PATH_DISCOVERY_TIME`` and prune old records."""
        if len(self._seen) >= self._prune_at:  # amortised O(1): prune when size doubles
            self._seen = {k: t for k, t in self._seen.items() if t >= now}
            self._prune_at = max(256, 2 * len(self._seen))
        self._seen[(orig, rreq_id)] = now + self._keep_s
