"""RoutingTable's next-hop and precursor indexes: random operation sequences give the same
answers as a plain model of the table that scans every entry, the indexes always equal a
scan of the table, and nothing outside the table can change what they index."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

import ugvnet
from ugvnet.routing.aodv.table import RouteEntry, RouteState, RoutingTable

VALID, INVALID, REPAIRING = RouteState.VALID, RouteState.INVALID, RouteState.REPAIRING
DELETE_PERIOD_S = 5.0
NODES = st.integers(0, 5)  # destinations, next hops and precursors share a small space


class Model:
    """The route table as RFC 3561 describes it, every question answered by a scan.

    Rows are plain dicts. Expiry as in §6.11: a valid row whose lifetime has passed
    becomes invalid for DELETE_PERIOD when it is looked up, and an invalid one past its
    lifetime is gone. Losing a neighbour (§6.11 case i) takes it out of every precursor
    list and reports the usable rows through it; the model deletes nothing there.
    """

    def __init__(self) -> None:
        self.rows: dict[int, dict] = {}

    def get(self, dest: int, now: float) -> dict | None:
        row = self.rows.get(dest)
        if row is None or row["life"] >= now:
            return row
        if row["state"] is VALID:
            row["state"], row["life"] = INVALID, row["life"] + DELETE_PERIOD_S
            if row["life"] >= now:
                return row
        del self.rows[dest]
        return None

    def usable(self, now: float) -> list[int]:
        return sorted(d for d, r in self.rows.items() if r["state"] is VALID and r["life"] >= now)

    def via(self, hop: int, now: float) -> list[int]:
        return [d for d in self.usable(now) if self.rows[d]["hop"] == hop]


def _row(entry: RouteEntry) -> tuple:
    return (entry.dest, entry.state, entry.lifetime_s, entry.next_hop, set(entry.precursors))


def _model_row(dest: int, row: dict) -> tuple:
    return (dest, row["state"], row["life"], row["hop"], row["pre"])


class SmallTable(RoutingTable):
    """Purges the whole table from 3 entries on (32 in use), so that lose_neighbour's
    purge runs in these small tables too."""

    __slots__ = ()
    _purge_min = 3


class TableAgainstModel(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.table = SmallTable(DELETE_PERIOD_S)
        self.model = Model()
        self.now = 0.0
        self.made: list[RouteEntry] = []  # every entry ever put, replaced ones included

    # -------------------------------------------------------------- writers
    @rule(
        dest=NODES,
        hop=NODES,
        state=st.sampled_from([VALID, INVALID, REPAIRING]),
        life=st.floats(-6.0, 6.0),
        pre=st.sets(NODES, max_size=3),
    )
    def put(self, dest: int, hop: int, state: RouteState, life: float, pre: set[int]) -> None:
        entry = RouteEntry(dest, 1, True, state, 2, hop, self.now + life, pre)
        self.table.put(entry)
        self.made.append(entry)
        self.model.rows[dest] = {
            "state": state,
            "life": self.now + life,
            "hop": hop,
            "pre": set(pre),
            "obj": entry,
        }

    def _both(self, dest: int) -> tuple[RouteEntry | None, dict | None]:
        """get() on both; they must agree on the entry."""
        entry, row = self.table.get(dest, self.now), self.model.get(dest, self.now)
        assert (entry is None) == (row is None)
        if entry is not None:
            assert row is not None and _row(entry) == _model_row(dest, row)
        return entry, row

    @rule(dest=NODES, hop=NODES)
    def set_next_hop(self, dest: int, hop: int) -> None:
        entry, row = self._both(dest)
        if entry is not None and row is not None:
            self.table.set_next_hop(entry, hop)
            row["hop"] = hop
            assert entry.next_hop == hop

    @rule(dest=NODES, neighbour=NODES)
    def add_precursor(self, dest: int, neighbour: int) -> None:
        entry, row = self._both(dest)
        if entry is not None and row is not None:
            self.table.add_precursor(entry, neighbour)
            row["pre"].add(neighbour)

    @rule(dest=NODES)
    def clear_precursors(self, dest: int) -> None:
        entry, row = self._both(dest)
        if entry is not None and row is not None:
            self.table.clear_precursors(entry)
            row["pre"] = set()
            assert entry.precursors == frozenset()

    @rule(dest=NODES)
    def invalidate(self, dest: int) -> None:
        """What the router does to a broken route (plain attributes, not indexed)."""
        entry, row = self._both(dest)
        if entry is not None and row is not None:
            entry.state, entry.lifetime_s = INVALID, self.now + DELETE_PERIOD_S
            row["state"], row["life"] = INVALID, self.now + DELETE_PERIOD_S

    @precondition(lambda self: self.made)
    @rule(data=st.data(), hop=NODES, neighbour=NODES)
    def change_a_replaced_entry(self, data: st.DataObject, hop: int, neighbour: int) -> None:
        """An entry the table no longer holds changes alone; the table's answers do not."""
        entry = data.draw(st.sampled_from(self.made))
        row = self.model.rows.get(entry.dest)
        if row is not None and row["obj"] is entry:
            return  # still the table's (or a dead entry no query can see any more)
        before = [_row(e) for e in self.table.valid_snapshot(self.now)]
        self.table.set_next_hop(entry, hop)
        self.table.add_precursor(entry, neighbour)
        assert entry.next_hop == hop and neighbour in entry.precursors
        self.table.clear_precursors(entry)
        assert [_row(e) for e in self.table.valid_snapshot(self.now)] == before

    @rule(neighbour=NODES)
    def lose_neighbour(self, neighbour: int) -> None:
        broken = self.table.lose_neighbour(neighbour, self.now)
        for row in self.model.rows.values():
            row["pre"].discard(neighbour)
        assert [e.dest for e in broken] == self.model.via(neighbour, self.now)
        for entry in broken:
            assert self.model.rows[entry.dest]["obj"] is entry  # the table's own entries

    @rule(neighbour=NODES)
    def remove_precursor(self, neighbour: int) -> None:
        self.table.remove_precursor(neighbour)
        for row in self.model.rows.values():
            row["pre"].discard(neighbour)

    @rule(dest=NODES, extra=st.floats(0.0, 8.0))
    def hold(self, dest: int, extra: float) -> None:
        self.table.hold(dest, self.now + extra, self.now)
        row = self.model.get(dest, self.now)
        if row is not None and not (row["state"] is VALID and row["life"] >= self.now):
            row["life"] = max(row["life"], self.now + extra)

    @rule(dt=st.floats(0.0, 4.0))
    def advance(self, dt: float) -> None:
        self.now += dt

    @rule()
    def entries(self) -> None:
        got = [_row(e) for e in self.table.entries(self.now)]
        want = []
        for dest in sorted(self.model.rows):
            row = self.model.get(dest, self.now)
            if row is not None:
                want.append(_model_row(dest, row))
        assert got == want

    # -------------------------------------------------------------- invariants
    @invariant()
    def answers_match_the_model(self) -> None:
        now = self.now
        usable = self.table.valid_snapshot(now)
        want = [_model_row(d, self.model.rows[d]) for d in self.model.usable(now)]
        assert [_row(e) for e in usable] == want
        for hop in range(6):
            assert [e.dest for e in self.table.valid_via(hop, now)] == self.model.via(hop, now)

    @invariant()
    def indexes_equal_a_scan_of_the_table(self) -> None:
        held = self.table._entries  # white box: the state the indexes summarise
        via: dict[int, set[int]] = {}
        used_by: dict[int, set[int]] = {}
        for dest, entry in held.items():
            assert entry.dest == dest
            via.setdefault(entry.next_hop, set()).add(dest)
            for neighbour in entry.precursors:
                used_by.setdefault(neighbour, set()).add(dest)
        assert self.table._via == via
        assert self.table._used_by == used_by


TableAgainstModel.TestCase.settings = settings(
    max_examples=300, stateful_step_count=40, deadline=None
)
test_table_against_model = TableAgainstModel.TestCase


def test_dest_next_hop_and_precursors_are_read_only_outside_the_table() -> None:
    table = RoutingTable(DELETE_PERIOD_S)
    entry = RouteEntry(4, 1, True, VALID, 2, 1, 10.0, {3})
    table.put(entry)
    with pytest.raises(AttributeError):
        entry.dest = 5  # type: ignore[misc]
    with pytest.raises(AttributeError):
        entry.next_hop = 2  # type: ignore[misc]
    with pytest.raises(AttributeError):
        entry.precursors = {5}  # type: ignore[misc]
    with pytest.raises(AttributeError):
        entry.precursors.add(5)  # type: ignore[attr-defined]
    assert entry.next_hop == 1 and entry.precursors == {3}
    table.set_next_hop(entry, 2)
    table.add_precursor(entry, 5)
    assert [e.dest for e in table.lose_neighbour(2, 0.0)] == [4]
    assert entry.precursors == {3, 5}
    table.lose_neighbour(5, 0.0)
    assert entry.precursors == {3}


def test_only_the_table_module_touches_the_indexed_fields() -> None:
    """The key and the indexes hold only if every change of ``_dest``, ``_next_hop`` and
    ``_precursors`` goes through RoutingTable: no other module of the package names them."""
    root = Path(ugvnet.__file__).parent
    owner = root / "routing" / "aodv" / "table.py"
    owned = ("_dest", "_next_hop", "_precursors")
    offenders = []
    for path in sorted(root.rglob("*.py")):
        if path == owner:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Attribute) and node.attr in owned:
                offenders.append(f"{path.relative_to(root)}:{node.lineno}")
    assert offenders == []
