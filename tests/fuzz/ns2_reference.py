"""A brute-force reference interpreter of ns-2 ``setdest`` semantics, for the property tests.

Independent of :mod:`ugvnet.mobility.ns2_trace`: it keeps each node's state (position, and
the leg in progress: start time, origin, destination, speed) and replays every command up
to the query time, one query at a time, with no segment table. Semantics (ns-2
``MobileNode::set_destination``): initial ``$node_(i) set X_|Y_`` lines apply at t = 0
before any ``$ns_ at`` event; events apply in time order, file order at equal times; a
``setdest`` starts from wherever the node is then and stops on arrival; speed 0 (or a
destination equal to the position) stops the node; ``set X_|Y_`` at t jumps there and
stops; ``Z_`` changes nothing in 2-D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """One trace command: ``kind`` is "X", "Y", "Z" or "dest"; ``initial`` marks a
    top-level ``$node_(i) set`` line (time 0, before every event)."""

    time_s: float
    node: int
    kind: str
    values: tuple[float, ...]
    initial: bool
    line: int


def _where(state: dict, t: float) -> tuple[float, float]:
    x, y = state["pos"]
    leg = state["leg"]
    if leg is None:
        return x, y
    start, (fx, fy), (tx, ty), speed = leg
    dist = math.hypot(tx - fx, ty - fy)
    travelled = speed * (t - start)
    if travelled >= dist:
        return tx, ty
    frac = travelled / dist
    return fx + (tx - fx) * frac, fy + (ty - fy) * frac


def position(commands: list[Command], node: int, t: float) -> tuple[float, float]:
    """Where ``node`` is at time ``t`` (s), replaying ``commands`` from scratch."""
    mine = [c for c in commands if c.node == node]
    mine.sort(key=lambda c: (c.time_s, 0 if c.initial else 1, c.line))
    state = {"pos": (0.0, 0.0), "leg": None}
    for c in mine:
        if c.time_s > t:
            break
        if c.kind == "Z":
            continue
        here = _where(state, c.time_s)
        if c.kind == "X":
            state = {"pos": (c.values[0], here[1]), "leg": None}
        elif c.kind == "Y":
            state = {"pos": (here[0], c.values[0]), "leg": None}
        else:
            x, y, speed = c.values
            if speed == 0 or (x, y) == here:
                state = {"pos": here, "leg": None}
            else:
                state = {"pos": here, "leg": (c.time_s, here, (x, y), speed)}
    return _where(state, t)


def to_text(commands: list[Command]) -> str:
    """The trace text of ``commands`` in line order (numbers written exactly, repr)."""
    lines = []
    for c in sorted(commands, key=lambda c: c.line):
        if c.kind == "dest":
            x, y, speed = c.values
            body = f"$node_({c.node}) setdest {x!r} {y!r} {speed!r}"
        else:
            body = f"$node_({c.node}) set {c.kind}_ {c.values[0]!r}"
        lines.append(body if c.initial else f'$ns_ at {c.time_s!r} "{body}"')
    return "\n".join(lines) + "\n"
