"""AODV state tables: routes (§2, §6.2), neighbours (§6.9) and the RREQ duplicate cache.

Sequence numbers are 32-bit unsigned values compared with signed 32-bit arithmetic, so
that comparison survives wrap-around (§6.1). Times are absolute simulation seconds.
Expiry is evaluated lazily against the ``now`` passed in, so the tables need no timers.
"""

from __future__ import annotations

from collections.abc import Iterable
from enum import Enum
from operator import attrgetter
from typing import TYPE_CHECKING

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


class RouteEntry:
    """One route table entry (§2): how to reach ``dest``.

    ``lifetime_s`` is the absolute expiry (valid) or deletion (invalid) time.
    ``precursors`` are the neighbours that use this node as next hop towards ``dest``
    (they get our RERR when the route breaks). ``active_until_s`` marks the entry as part
    of an active route (it carried an RREP or data recently), which decides whether
    Hellos are due in the "active-routes" Hello mode.

    ``dest``, ``next_hop`` and ``precursors`` are read-only here: the :class:`RoutingTable`
    holding the entry keys it by ``dest`` and indexes it by the other two, so only its
    :meth:`~RoutingTable.set_next_hop`, :meth:`~RoutingTable.add_precursor` and
    :meth:`~RoutingTable.clear_precursors` change them (``precursors`` is a frozenset, and
    assigning any of the three raises AttributeError). The other fields are plain
    attributes.
    """

    __slots__ = (
        "_dest",
        "dest_seq",
        "valid_seq",
        "state",
        "hop_count",
        "_next_hop",
        "lifetime_s",
        "_precursors",
        "active_until_s",
    )

    def __init__(
        self,
        dest: int,
        dest_seq: int,
        valid_seq: bool,
        state: RouteState,
        hop_count: int,
        next_hop: int,
        lifetime_s: float,
        precursors: Iterable[int] = (),
        active_until_s: float = float("-inf"),
    ) -> None:
        self._dest = dest
        self.dest_seq = dest_seq
        self.valid_seq = valid_seq
        self.state = state
        self.hop_count = hop_count
        self._next_hop = next_hop
        self.lifetime_s = lifetime_s
        self._precursors = frozenset(precursors)
        self.active_until_s = active_until_s

    if TYPE_CHECKING:

        @property
        def dest(self) -> int:
            """The destination this entry is the route to (the table's key)."""

        @property
        def next_hop(self) -> int:
            """The neighbour that packets for ``dest`` go to."""

        @property
        def precursors(self) -> frozenset[int]:
            """The neighbours that use this node towards ``dest`` (§2)."""

    else:
        # Read-only views with a C getter: read per forwarded packet and per Hello. Per
        # read (timeit, loop included): slot 20 ns, this 35 ns, a Python-level property 70 ns
        dest = property(attrgetter("_dest"), doc="The destination (the table's key).")
        next_hop = property(attrgetter("_next_hop"), doc="The neighbour towards ``dest``.")
        precursors = property(
            attrgetter("_precursors"), doc="The neighbours that use this node towards ``dest``."
        )

    def is_valid(self, now: float) -> bool:
        """Usable for forwarding at ``now``: marked valid and not expired."""
        return self.state is ROUTE_VALID and self.lifetime_s >= now

    def __repr__(self) -> str:
        return (
            f"RouteEntry(dest={self._dest}, dest_seq={self.dest_seq}, "
            f"valid_seq={self.valid_seq}, state={self.state}, hop_count={self.hop_count}, "
            f"next_hop={self._next_hop}, lifetime_s={self.lifetime_s}, "
            f"precursors={set(self._precursors)}, "
            f"active_until_s={self.active_until_s})"
        )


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


_by_dest = attrgetter("_dest")  # sort key: an entry's destination


class RoutingTable:
    """Route entries by destination, indexed by next hop and by precursor.

    Expiry is lazy: looking an entry up at ``now`` turns a valid entry whose lifetime has
    passed into an invalid one kept for DELETE_PERIOD (§6.11), and deletes an invalid
    entry whose DELETE_PERIOD has passed.

    The table owns its entries' ``next_hop`` and ``precursors``: it keeps, for every
    neighbour, the destinations routed through it and those listing it as a precursor,
    so that losing a neighbour (:meth:`lose_neighbour`, about once per contact) touches
    only the entries concerned instead of the whole table. Changes go through
    :meth:`set_next_hop`, :meth:`add_precursor` and :meth:`clear_precursors`; on an
    entry no longer in the table (replaced or deleted) they change the entry alone.
    """

    __slots__ = ("_entries", "_delete_period_s", "_via", "_used_by", "_purge_at")

    _purge_min = 32  # entries: a smaller table is never purged whole

    def __init__(self, delete_period_s: float) -> None:
        self._entries: dict[int, RouteEntry] = {}
        self._delete_period_s = delete_period_s
        self._via: dict[int, set[int]] = {}  # next hop -> destinations of the entries
        self._used_by: dict[int, set[int]] = {}  # precursor -> destinations listing it
        self._purge_at = self._purge_min  # table size at which lose_neighbour purges

    # ------------------------------------------------------------------ writers
    def put(self, entry: RouteEntry) -> None:
        """Insert or replace the entry for ``entry.dest``."""
        dest = entry._dest
        entries = self._entries
        old = entries.get(dest)
        if old is entry:
            return
        if old is not None:
            self._unindex(old)
        entries[dest] = entry  # a replaced key keeps its place in the dict
        via = self._via.get(entry._next_hop)
        if via is None:
            self._via[entry._next_hop] = {dest}
        else:
            via.add(dest)
        for neighbour in entry._precursors:  # (a new route has none)
            self._used_by.setdefault(neighbour, set()).add(dest)

    def _unindex(self, entry: RouteEntry) -> None:
        """Take the entry that leaves the table out of both indexes."""
        dest = entry._dest
        via = self._via[entry._next_hop]
        via.discard(dest)
        if not via:
            del self._via[entry._next_hop]
        for neighbour in entry._precursors:
            _discard(self._used_by, neighbour, dest)

    def set_next_hop(self, entry: RouteEntry, next_hop: int) -> None:
        """Route ``entry`` through neighbour ``next_hop``."""
        old = entry._next_hop
        if old == next_hop:
            return
        entry._next_hop = next_hop
        dest = entry._dest
        if self._entries.get(dest) is entry:  # (else a replaced entry: no index)
            index = self._via
            via = index[old]
            via.discard(dest)
            if not via:
                del index[old]
            new = index.get(next_hop)
            if new is None:
                index[next_hop] = {dest}
            else:
                new.add(dest)

    def add_precursor(self, entry: RouteEntry, neighbour: int) -> None:
        """List ``neighbour`` among the precursors of ``entry`` (§6.2, §6.6.2, §6.7)."""
        if neighbour in entry._precursors:
            return
        entry._precursors = entry._precursors | {neighbour}
        if self._entries.get(entry._dest) is entry:
            self._used_by.setdefault(neighbour, set()).add(entry._dest)

    def clear_precursors(self, entry: RouteEntry) -> None:
        """Empty the precursor list of ``entry`` (its RERR went out, §6.11)."""
        old = entry._precursors
        if not old:
            return
        entry._precursors = _NO_PRECURSORS
        if self._entries.get(entry._dest) is entry:
            for neighbour in old:
                _discard(self._used_by, neighbour, entry._dest)

    def hold(self, dest: int, until_s: float, now: float) -> None:
        """Keep an unusable entry for ``dest`` at least until ``until_s`` (§6.4: an entry
        waiting for an RREP is not expunged before now + 2 * NET_TRAVERSAL_TIME)."""
        entry = self.get(dest, now)
        if entry is not None and not entry.is_valid(now):
            entry.lifetime_s = max(entry.lifetime_s, until_s)

    def remove_precursor(self, neighbour: int) -> None:
        """Take ``neighbour`` out of every precursor list (its link is lost)."""
        entries = self._entries
        for dest in self._used_by.pop(neighbour, ()):
            entry = entries[dest]
            entry._precursors = entry._precursors - {neighbour}

    def lose_neighbour(self, neighbour: int, now: float) -> list[RouteEntry]:
        """:meth:`remove_precursor`, then :meth:`valid_via`: the entries that the lost
        link breaks (§6.11 case i), sorted by destination.

        It also deletes entries that :meth:`get` would delete at ``now`` (past their
        DELETE_PERIOD; no query can see them any more): those through ``neighbour``, and
        every one whenever the table has doubled since the last such purge (amortised
        O(1) per entry put). Routes broken by a RERR, by expiry or by an earlier loss are
        reached by neither index, and without the purge they would stay until their
        destination is looked up: a 100-node, 100 s run's tables ended twice the size."""
        self.remove_precursor(neighbour)
        entries = self._entries
        if len(entries) >= self._purge_at:
            self._purge(now)
        via = self._via.get(neighbour)
        if via is None:
            return []
        valid = ROUTE_VALID  # RouteEntry.is_valid, inlined
        delete_period_s = self._delete_period_s
        broken = []
        dead = []
        for dest in via:
            entry = entries[dest]
            life = entry.lifetime_s
            if life >= now:
                if entry.state is valid:
                    broken.append(entry)
            elif entry.state is not valid or life + delete_period_s < now:
                dead.append(dest)  # exactly get()'s test for deletion
        for dest in dead:
            self._unindex(entries.pop(dest))
        broken.sort(key=_by_dest)
        return broken

    def _purge(self, now: float) -> None:
        """Delete every entry that :meth:`get` would delete at ``now``."""
        valid = ROUTE_VALID
        delete_period_s = self._delete_period_s
        entries = self._entries
        dead = [
            dest
            for dest, e in entries.items()
            if e.lifetime_s < now and (e.state is not valid or e.lifetime_s + delete_period_s < now)
        ]
        for dest in dead:
            self._unindex(entries.pop(dest))
        self._purge_at = max(self._purge_min, 2 * len(entries))

    # ------------------------------------------------------------------ readers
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
        self._unindex(self._entries.pop(dest))
        return None

    def valid(self, dest: int, now: float) -> RouteEntry | None:
        """The entry for ``dest`` if it is usable at ``now``, else None."""
        entry = self._entries.get(dest)
        if entry is not None and entry.is_valid(now):
            return entry
        return None

    def valid_via(self, next_hop: int, now: float) -> list[RouteEntry]:
        """Usable entries whose next hop is ``next_hop``, sorted by destination."""
        entries = self._entries
        usable = [entries[d] for d in self._via.get(next_hop, ())]
        return sorted((e for e in usable if e.is_valid(now)), key=_by_dest)

    def live_via(self, next_hop: int, now: float) -> list[RouteEntry]:
        """Every entry still in the table at ``now`` (valid or invalid, as :meth:`get`
        decides) whose next hop is ``next_hop``, sorted by destination."""
        live = (self.get(d, now) for d in sorted(self._via.get(next_hop, ())))
        return [e for e in live if e is not None and e._next_hop == next_hop]

    def any_active(self, now: float) -> bool:
        """Whether some usable entry is marked part of an active route at ``now``."""
        valid = ROUTE_VALID
        for e in self._entries.values():  # a loop, not any(genexpr): half the cost per entry
            if e.active_until_s >= now and e.lifetime_s >= now and e.state is valid:
                return True
        return False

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


_NO_PRECURSORS: frozenset[int] = frozenset()


def _discard(index: dict[int, set[int]], key: int, dest: int) -> None:
    """Take ``dest`` out of ``index[key]``, dropping the key once its set is empty."""
    dests = index[key]
    dests.discard(dest)
    if not dests:
        del index[key]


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
