"""``rerr_scope = "every-entry"``: ns-3 3.44's RERR bookkeeping (docs/ns3-validation.md,
item 16), against the RFC 3561 §6.11 default. Each scenario follows the ns-3 functions
named in its docstring: ``SendRerrWhenBreaksLinkToNextHop``, ``RecvError``,
``SendRerrMessage``, ``SendRerrWhenNoRouteToForward`` (``aodv-routing-protocol.cc``) and
``RoutingTable::GetListOfDestinationWithNextHop`` (``aodv-rtable.cc``)."""

from __future__ import annotations

import pytest

from ugvnet.routing.aodv.messages import Rerr, Rrep, Rreq, decode, encode, make_hello
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import (
    BROADCAST,
    ControlReceived,
    DataPacket,
    DataReceived,
    LinkFailure,
    SendControl,
)

RFC = AodvParams()
NS3 = AodvParams(rerr_scope="every-entry")


def rx(router, now, msg, sender, ttl=1):
    return router.handle(now, ControlReceived(encode(msg), sender, ttl))


def rerrs(actions):
    """(next hop, sorted unreachable destinations) of every RERR among ``actions``."""
    out = []
    for a in actions:
        if isinstance(a, SendControl):
            m = decode(a.payload)
            if isinstance(m, Rerr):
                out.append((a.next_hop, sorted(d for d, _ in m.unreachable)))
    return out


def relay(params, lifetime_ms=6000):
    """Node 2 relays for 9 (next hop 3, from an RREP at 0.1 s) with node 1 as the single
    precursor of the routes to 9 and to 3; its entries for 1 (from 1's RREQ at 0 s) and
    for 3 last ACTIVE_ROUTE_TIMEOUT (3 s)."""
    r = AodvRouter(2, params)
    rx(r, 0.0, Rreq(1, 9, 0, 0, 1, hop_count=0, unknown_seq=True), sender=1, ttl=5)
    rx(r, 0.1, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=lifetime_ms, hop_count=1), 3)
    assert r.routes.valid(9, 0.1).precursors == {1} == r.routes.valid(3, 0.1).precursors
    return r


def hello(r, now, sender):
    rx(r, now, make_hello(sender, seq=1, lifetime_ms=2000), sender=sender)


@pytest.mark.parametrize(("params", "sent"), [(RFC, []), (NS3, [(1, [3, 9])])])
def test_a_break_reports_invalid_routes_that_keep_their_precursors(params, sent) -> None:
    """At 7 s the route to 9 has expired (6.1 s) and the one to 3 too, both still in the
    table for DELETE_PERIOD. §6.11 case (i) reports only routes that the break makes
    invalid, so nothing; ns-3 lists every entry through 3 and 3's own one
    (``GetListOfDestinationWithNextHop`` does not look at the flag) to their precursor."""
    r = relay(params)
    hello(r, 6.9, 1)  # a valid route to the precursor
    assert r.routes.valid(9, 7.0) is None and r.routes.get(9, 7.0) is not None
    assert rerrs(r.handle(7.0, LinkFailure(3, payload=b"\x00"))) == sent


@pytest.mark.parametrize(("params", "kept"), [(RFC, False), (NS3, True)])
def test_precursor_lists_outlive_their_rerr_and_the_lost_precursor(params, kept) -> None:
    """The RFC default empties a precursor list once its RERR is sent and forgets a lost
    neighbour as a precursor; ns-3 never deletes a precursor (no ``DeletePrecursor`` call
    in its AODV), so the list survives both."""
    r = relay(params)
    assert rerrs(r.handle(1.0, LinkFailure(3, payload=b"\x00"))) == [(1, [3, 9])]
    assert (r.routes.get(9, 1.0).precursors == {1}) is kept
    r.handle(1.1, LinkFailure(1, payload=b"\x00"))
    assert (r.routes.get(9, 1.1).precursors == {1}) is kept


def test_a_received_rerr_is_passed_on_for_an_invalid_route_and_to_its_sender() -> None:
    """``RecvError`` takes the RERR's destinations that have *any* entry through its
    sender and sends to all their precursors, the sender included. Here 9's route has
    expired (RFC: nothing to pass on) and its precursors are 1 and the sender 3: ns-3
    broadcasts (two precursors); the RFC, with a valid route, would unicast to 1 only."""
    for params, sent in [(RFC, []), (NS3, [(BROADCAST, [9])])]:
        r = relay(params)
        r.routes.add_precursor(r.routes.get(9, 0.2), 3)
        hello(r, 6.9, 1)
        assert rerrs(rx(r, 7.0, Rerr(((9, 6),)), sender=3)) == sent
    for params, sent in [(RFC, [(1, [9])]), (NS3, [(BROADCAST, [9])])]:
        r = relay(params)
        r.routes.add_precursor(r.routes.get(9, 0.2), 3)
        assert rerrs(rx(r, 1.0, Rerr(((9, 6),)), sender=3)) == sent
        assert r.routes.valid(9, 1.0) is None


@pytest.mark.parametrize(("params", "sent"), [(RFC, [(1, [9])]), (NS3, [])])
def test_a_single_precursor_without_a_valid_route_gets_nothing(params, sent) -> None:
    """``SendRerrMessage`` unicasts to a single precursor only ``if LookupValidRoute``;
    the route to 1 expired at 3 s. The RFC default sends to the neighbour directly (the
    route to 3 expired at 3.1 s, so only 9 is reported)."""
    r = relay(params)
    assert rerrs(r.handle(3.5, LinkFailure(3, payload=b"\x00"))) == sent


def test_several_precursors_broadcast_only_when_one_has_a_valid_route() -> None:
    """``SendRerrMessage`` broadcasts on the interfaces with a valid route to some
    precursor: none valid, no RERR."""
    r = relay(NS3)
    r.routes.add_precursor(r.routes.get(9, 0.2), 5)
    assert rerrs(r.handle(3.5, LinkFailure(3, payload=b"\x00"))) == []
    r = relay(NS3)
    r.routes.add_precursor(r.routes.get(9, 0.2), 5)
    hello(r, 3.4, 5)
    assert rerrs(r.handle(3.5, LinkFailure(3, payload=b"\x00"))) == [(BROADCAST, [3, 9])]


@pytest.mark.parametrize(("params", "broken"), [(RFC, True), (NS3, False)])
def test_a_lost_neighbour_without_an_entry_breaks_nothing(params, broken) -> None:
    """``SendRerrWhenBreaksLinkToNextHop`` returns at once when ``LookupRoute(nextHop)``
    finds nothing, before ``InvalidateRoutesWithDst``: 3's own entry was deleted (expiry at
    3.1 s plus DELETE_PERIOD, 15 s) while the 60 s route to 9 through it lives on."""
    r = relay(params, lifetime_ms=60_000)
    hello(r, 19.9, 1)
    assert r.routes.get(3, 20.0) is None and r.routes.valid(9, 20.0) is not None
    out = r.handle(20.0, LinkFailure(3, payload=b"\x00"))
    assert (r.routes.valid(9, 20.0) is None) is broken
    assert rerrs(out) == ([(1, [9])] if broken else [])


def test_a_rerr_for_an_unforwardable_packet_goes_back_towards_its_source() -> None:
    """``SendRerrWhenNoRouteToForward`` sends to the next hop of the valid route to the
    packet's IP source (here 1, although the packet came from 4), else broadcasts; §6.11
    case (ii) sends to the neighbour the packet came from."""
    packet = DataPacket(uid=1, src=0, dst=8, size_bytes=512, created_s=0.0, ttl=64)
    for params, sent in [(RFC, [(4, [8])]), (NS3, [(1, [8])])]:
        r = relay(params)
        assert rerrs(r.handle(0.5, DataReceived(packet, 4))) == sent
    r = relay(NS3)
    assert rerrs(r.handle(6.0, DataReceived(packet, 4))) == [(BROADCAST, [8])]  # 0's expired


@pytest.mark.parametrize(("params", "left"), [(RFC, {1}), (NS3, set())])
def test_an_rrep_that_updates_a_route_empties_its_precursors(params, left) -> None:
    """ns-3's ``RecvReply`` updates a route by ``Update(newEntry)``, a fresh entry without
    precursors; the RFC default updates the fields and keeps the list. (The RREP is for
    this node, so it adds no precursor of its own.)"""
    r = relay(params)
    rx(r, 0.5, Rrep(dest=9, dest_seq=6, orig=2, lifetime_ms=6000, hop_count=1), 4)
    assert r.routes.valid(9, 0.5).next_hop == 4
    assert set(r.routes.valid(9, 0.5).precursors) == left


def test_only_unicast_rerrs_count_against_the_rate_limit() -> None:
    """``SendRerrMessage`` increments ``m_rerrCount`` only for a unicast; a broadcast RERR
    (several precursors) leaves the limit's room, so a unicast in the same second passes."""
    sent = {}
    for name, scope in [("rfc", "rfc"), ("ns3", "every-entry")]:
        r = relay(AodvParams(rerr_scope=scope, rerr_ratelimit=1))
        r.routes.add_precursor(r.routes.get(9, 0.2), 5)
        hello(r, 0.2, 5)
        rx(r, 0.3, Rrep(dest=7, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), 6)
        assert r.routes.valid(7, 0.3).precursors == {1}
        first = rerrs(r.handle(0.5, LinkFailure(3, payload=b"\x00")))
        second = rerrs(r.handle(0.6, LinkFailure(6, payload=b"\x00")))
        sent[name] = (first, second)
    assert sent["rfc"] == ([(BROADCAST, [3, 9])], [])
    assert sent["ns3"] == ([(BROADCAST, [3, 9])], [(1, [6, 7])])


def test_an_unknown_rerr_scope_is_rejected() -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        AodvParams(rerr_scope="all")
