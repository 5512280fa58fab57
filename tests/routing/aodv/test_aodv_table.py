"""§6.1 sequence-number arithmetic and freshness rules, route/neighbour/RREQ tables."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ugvnet.routing.aodv.table import (
    NeighbourTable,
    RouteEntry,
    RouteState,
    RoutingTable,
    RreqCache,
    offers_fresher_route,
    seq_increment,
    seq_max,
    seq_newer,
)

U32 = 2**32


def _entry(
    seq: int = 10, hops: int = 3, valid_seq: bool = True, state=RouteState.VALID, life=100.0
):
    return RouteEntry(7, seq, valid_seq, state, hops, 1, life)


def test_sequence_numbers_compare_with_signed_32_bit_arithmetic() -> None:
    assert seq_newer(5, 4) and not seq_newer(4, 5) and not seq_newer(4, 4)
    # across the wrap: 0 is newer than 2^32 - 1, and 3 newer than 2^32 - 10
    assert seq_newer(0, U32 - 1)
    assert seq_newer(3, U32 - 10)
    assert not seq_newer(U32 - 10, 3)
    assert seq_increment(U32 - 1) == 0  # §6.1 rollover
    assert seq_max(U32 - 1, 2) == 2


@settings(max_examples=200, deadline=None)
@given(st.integers(0, U32 - 1), st.integers(1, 2**31 - 1))
def test_newer_is_a_strict_order_within_half_the_space(a: int, k: int) -> None:
    b = (a + k) % U32  # b is k steps after a, so fresher as long as k < 2^31
    assert seq_newer(b, a)
    assert not seq_newer(a, b)


def test_freshness_rules_of_section_6() -> None:
    now = 0.0
    e = _entry(seq=10, hops=3)
    assert offers_fresher_route(None, 1, 9, now)  # no entry
    assert offers_fresher_route(_entry(valid_seq=False), 1, 9, now)  # entry's seq unknown
    assert offers_fresher_route(e, 11, 9, now)  # fresher seq wins even if longer
    assert not offers_fresher_route(e, 9, 1, now)  # older seq loses even if shorter
    assert offers_fresher_route(e, 10, 2, now)  # same seq, fewer hops
    assert not offers_fresher_route(e, 10, 3, now)  # same seq, same hops
    assert offers_fresher_route(_entry(state=RouteState.INVALID), 10, 5, now)  # same seq, invalid
    assert offers_fresher_route(_entry(life=-1.0), 10, 5, now)  # same seq, expired
    assert not offers_fresher_route(e, None, 1, now)  # no seq never overrides a known one
    assert offers_fresher_route(e, 0, 1, now) is False  # 0 is older than 10


def test_routing_table_expires_to_invalid_then_deletes_after_delete_period() -> None:
    t = RoutingTable(delete_period_s=15.0)
    t.put(_entry(life=10.0))
    assert t.valid(7, 10.0) is not None
    assert t.valid(7, 10.5) is None
    e = t.get(7, 10.5)
    assert e is not None and e.state is RouteState.INVALID and e.lifetime_s == 25.0
    assert t.get(7, 25.0) is not None
    assert t.get(7, 25.5) is None and len(t) == 0


def test_neighbour_table_expiry_and_refresh() -> None:
    nt = NeighbourTable()
    assert not nt.refresh(3, 0.0, 2.0)  # unknown neighbours are not created by refresh
    nt.heard(3, 0.0, 2.0)
    assert nt.expires_at(3) == 2.0
    assert nt.refresh(3, 1.5, 2.0) and nt.expires_at(3) == 3.5
    assert nt.current(3.5) == {3: 1.5}
    assert nt.current(3.6) == {}


def test_rreq_cache_remembers_for_path_discovery_time() -> None:
    c = RreqCache(keep_s=5.6)
    c.add(1, 9, 0.0)
    assert c.seen(1, 9, 5.6) and not c.seen(1, 9, 5.61)
    assert not c.seen(1, 10, 1.0) and not c.seen(2, 9, 1.0)
    for k in range(1000):  # pruning keeps live records
        c.add(3, k, 10.0 + k * 0.001)
    assert c.seen(3, 999, 11.0) and not c.seen(1, 9, 11.0)


_STATES = st.sampled_from([RouteState.VALID, RouteState.INVALID, RouteState.REPAIRING])


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            _STATES,
            st.integers(0, 4),  # next hop
            st.floats(0.0, 40.0),  # lifetime
            st.sets(st.integers(0, 4), max_size=3),  # precursors
        ),
        max_size=12,
    ),
    neighbour=st.integers(0, 4),
    now=st.floats(0.0, 40.0),
)
def test_losing_a_neighbour_in_one_pass_matches_the_two_passes_and_lazy_deletion(
    rows, neighbour: int, now: float
) -> None:
    """lose_neighbour = remove_precursor, then valid_via (§6.11 case i), and the entries it
    deletes on the way are those get() deletes: every later query answers the same."""

    def build() -> RoutingTable:
        table = RoutingTable(delete_period_s=5.0)
        for dest, (state, hop, life, pre) in enumerate(rows):
            table.put(RouteEntry(dest, 1, True, state, 2, hop, life, set(pre)))
        return table

    one, two = build(), build()
    broken = one.lose_neighbour(neighbour, now)
    two.remove_precursor(neighbour)
    expected = two.valid_via(neighbour, now)
    assert [e.dest for e in broken] == [e.dest for e in expected]
    later = now + 1.0
    for t in (now, later):  # get() also turns expired valid entries invalid: compare all
        seen_one = [(e.dest, e.state, e.lifetime_s, e.precursors) for e in one.entries(t)]
        seen_two = [(e.dest, e.state, e.lifetime_s, e.precursors) for e in two.entries(t)]
        assert seen_one == seen_two
    assert all(neighbour not in e.precursors for e in one.entries(later))


@given(
    heard_at=st.floats(0.0, 10.0),
    gap=st.floats(0.0, 3.0),
    first_life=st.floats(0.1, 5.0),
    life=st.floats(0.1, 5.0),
    default=st.floats(0.1, 5.0),
)
def test_a_hello_from_a_known_neighbour_expires_at_the_later_of_its_two_lifetimes(
    heard_at: float, gap: float, first_life: float, life: float, default: float
) -> None:
    """§6.9: a Hello keeps the neighbour for the Hello's lifetime, and any packet from a
    known neighbour keeps it for the default one: the later of the two counts."""
    table = NeighbourTable()
    assert table.hello(3, heard_at, first_life, default) is True  # new neighbour
    assert table.expires_at(3) == heard_at + first_life
    now = heard_at + gap
    assert table.hello(3, now, life, default) is False  # known
    assert table.expires_at(3) == max(heard_at + first_life, now + life, now + default)
