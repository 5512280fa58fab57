"""The extension points AODV-LocPred builds on, and the registry entry."""

from __future__ import annotations

import pytest
from aodv_harness import Net

from ugvnet.errors import InputError
from ugvnet.routing import registry
from ugvnet.routing.aodv.messages import Extension, Rerr, Rrep, Rreq, decode, encode, make_hello
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import (
    ControlReceived,
    DataPacket,
    DataReceived,
    LinkFailure,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)

TAG = 42  # an extension type of our own (1..127 are skippable, RFC 3561 §7)


class WindowedRouter(AodvRouter):
    """Answers the copy of an RREQ with the largest ``TAG`` extension value seen in a window."""

    def __init__(self, address, params=None):
        super().__init__(address, params)
        self.copies: dict[tuple[int, int], list[tuple[int, Rreq, int, int]]] = {}
        self.hellos: list[tuple[float, int, tuple[Extension, ...]]] = []

    def on_first_rreq(self, now, rreq, sender, ttl):
        if rreq.dest != self.address:
            return super().on_first_rreq(now, rreq, sender, ttl)
        self.copies[(rreq.orig, rreq.rreq_id)] = [(_score(rreq), rreq, sender, ttl)]
        return [SetTimer(("test.window", rreq.orig, rreq.rreq_id), now + 0.05)]

    def on_duplicate_rreq(self, now, rreq, sender, ttl):
        window = self.copies.get((rreq.orig, rreq.rreq_id))
        if window is not None:
            window.append((_score(rreq), rreq, sender, ttl))
        return []

    def on_timer(self, now, key):
        if key[0] != "test.window":
            return super().on_timer(now, key)
        _, best, sender, ttl = max(self.copies.pop(key[1:]), key=lambda c: c[0])
        return self.process_rreq(now, best, sender, ttl)

    def outgoing_rreq_extensions(self, now, rreq, received_from):
        # every node adds its own address to the score: paths through big numbers win
        return (Extension(TAG, bytes([_score(rreq) + self.address])),)

    def hello_extensions(self, now):
        return (Extension(TAG, b"hi"),)

    def on_hello(self, now, sender, hello):
        self.hellos.append((now, sender, hello.extensions))
        return []


def _score(rreq: Rreq) -> int:
    return next((e.data[0] for e in rreq.extensions if e.type == TAG), 0)


def test_a_subclass_can_collect_rreq_copies_and_answer_the_best() -> None:
    # 0 - 1 - 3 and 0 - 2 - 3: both copies reach 3 at the same time, 2's scores higher
    net = Net(4, [(0, 1), (0, 2), (1, 3), (2, 3)], router_cls=WindowedRouter)
    net.start()
    net.send(1.0, 0, 3)
    net.run(2.0)
    rreps = [(n, a.next_hop) for _, n, a, m in net.control(kind=Rrep) if m.orig == 0]
    assert rreps[0] == (3, 2)  # the destination answered through 2, not the first copy (1)
    ((_, _, p),) = net.delivered
    assert p.visited == (0, 2, 3)


def test_forwarded_rreqs_carry_the_extensions_the_hook_builds() -> None:
    r = WindowedRouter(5)
    rreq = Rreq(
        1,
        dest=9,
        dest_seq=0,
        orig=0,
        orig_seq=1,
        unknown_seq=True,
        extensions=(Extension(TAG, b"\x07"),),
    )
    (out,) = [
        a for a in r.handle(0.0, ControlReceived(encode(rreq), 1, 4)) if isinstance(a, SendControl)
    ]
    assert decode(out.payload).extensions == (Extension(TAG, bytes([7 + 5])),)


def test_default_forwarding_keeps_received_extensions() -> None:
    r = AodvRouter(5)
    ext = (Extension(TAG, b"abc"), Extension(1, b"\x00\x00\x03\xe8"))
    rreq = Rreq(1, dest=9, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True, extensions=ext)
    (out,) = [
        a for a in r.handle(0.0, ControlReceived(encode(rreq), 1, 4)) if isinstance(a, SendControl)
    ]
    assert decode(out.payload).extensions == ext


def test_hello_extensions_reach_on_hello_and_neighbour_query() -> None:
    sender, receiver = WindowedRouter(1, AodvParams(hello_mode="all")), WindowedRouter(2)
    (hello,) = [
        a for a in sender.handle(3.0, TimerExpired(("hello",))) if isinstance(a, SendControl)
    ]
    receiver.handle(3.0, ControlReceived(hello.payload, 1, 1))
    assert receiver.hellos == [(3.0, 1, (Extension(TAG, b"hi"),))]
    assert receiver.current_neighbours(4.0) == {1: 3.0}
    assert receiver.current_neighbours(5.5) == {}


class LocalForwarder(AodvRouter):
    """Hands packets without a route to the smallest-numbered unvisited neighbour."""

    def forward_without_route(self, now, packet, came_from, broken_next_hop):
        options = [
            n
            for n in self.current_neighbours(now)
            if n not in packet.visited and n != broken_next_hop
        ]
        if not options:
            return super().forward_without_route(now, packet, came_from, broken_next_hop)
        return self.send_data(now, packet, options[0], came_from)


def test_forward_without_route_can_forward_locally_and_fall_back() -> None:
    r = LocalForwarder(3)
    r.handle(0.0, ControlReceived(encode(make_hello(7, 1, 2000)), 7, 1))
    p = DataPacket(uid=1, src=0, dst=9, size_bytes=10, created_s=0.0, visited=(0,))
    (send,) = r.handle(0.5, DataReceived(p, sender=0))
    assert isinstance(send, SendData) and (send.next_hop, send.packet.visited) == (7, (0, 3))
    q = DataPacket(uid=2, src=0, dst=9, size_bytes=10, created_s=0.0, visited=(0, 7))
    out = r.handle(0.6, DataReceived(q, sender=7))  # no unvisited neighbour: RFC default
    assert [type(a).__name__ for a in out] == ["SendControl", "Drop"]


class PreferOdd(AodvRouter):
    """Replaces a same-seq route only by one through an odd-numbered neighbour."""

    def should_update_route(self, now, entry, seq, hop_count, next_hop, message):
        if entry is not None and entry.valid_seq and seq == entry.dest_seq and entry.is_valid(now):
            return next_hop % 2 == 1
        return super().should_update_route(now, entry, seq, hop_count, next_hop, message)


def test_should_update_route_decides_between_rreps() -> None:
    r = PreferOdd(0)
    for sender, hops in ((2, 1), (4, 0), (5, 6)):
        rrep = Rrep(dest=9, dest_seq=3, orig=0, lifetime_ms=6000, hop_count=hops)
        r.handle(0.1, ControlReceived(encode(rrep), sender, 1))
    assert r.routes.valid(9, 0.1).next_hop == 5  # longer, but the hook preferred it


def test_registry_builds_aodv_from_mapping_and_reports_bad_values() -> None:
    factory = registry.get("aodv")
    r = factory(3, {"hello_mode": "all", "buffer_packets": 8})
    assert isinstance(r, AodvRouter) and r.address == 3
    assert r.params.hello_mode == "all" and r.params.buffer_packets == 8
    assert factory(1, None).params == AodvParams()
    with pytest.raises(InputError, match="protocol.params.net_diameter"):
        factory(0, {"net_diameter": 0})
    assert "aodv" in registry.available()


class QuietOnBreak(AodvRouter):
    """Forgets precursors when a neighbour is lost, so no RERR goes out (LocPred's choice)."""

    lost: list[int]

    def on_neighbour_lost(self, now, neighbour):
        self.lost = [*getattr(self, "lost", []), neighbour]
        for entry in self.routes.valid_via(neighbour, now):
            self.routes.clear_precursors(entry)
        return []


def test_on_neighbour_lost_runs_before_the_rerr_is_built() -> None:
    def rerr_count(cls) -> tuple[int, list[int]]:
        net = Net(4, [(0, 1), (1, 2), (2, 3)], router_cls=cls)
        net.start()
        net.send(1.0, 0, 3)
        net.run(1.5)
        net.inject(1.5, 2, LinkFailure(3))
        net.run(1.6)
        rerrs = net.control(node=2, kind=Rerr)
        return len(rerrs), getattr(net.routers[2], "lost", [])

    assert rerr_count(AodvRouter)[0] == 1
    assert rerr_count(QuietOnBreak) == (0, [3])
