"""The opt-in AodvParams switch ``rrep_via_invalid_reverse_route`` (docs/ns3-validation.md,
item 12).

ns-3 3.44's ``RoutingProtocol::RecvReply``, for an RREP it is not the originator of, looks
the reverse route up with ``m_routingTable.LookupRoute(rrepHeader.GetOrigin(), toOrigin)``
(any flag, not ``LookupValidRoute``) and drops the RREP ("Impossible! drop.") only when
there is no entry or its flag is ``IN_SEARCH``; otherwise it sets the entry's lifetime to
``max(ActiveRouteTimeout, GetLifeTime())``, leaves its flag as it is, and sends the RREP to
``toOrigin.GetNextHop()`` with the IP TTL it arrived with minus one, after dropping it
if that TTL was below 2 ("TTL exceeded"). RFC 3561 §6.7 forwards the RREP "using the
reverse route", which is only usable while valid; the default drops an RREP whose reverse
route is invalid.
"""

from __future__ import annotations

from ugvnet.routing.aodv.messages import Rrep, Rreq, decode, encode
from ugvnet.routing.aodv.params import NS3_AODV_SWITCHES, AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.aodv.table import RouteState
from ugvnet.routing.base import AppSend, ControlReceived, DataPacket, SendControl

ART = 3.0  # ACTIVE_ROUTE_TIMEOUT (s)


def rx(router, now, msg, sender, ttl=5):
    return router.handle(now, ControlReceived(encode(msg), sender, ttl))


def rreps(actions, with_ttl=False):
    out = []
    for a in actions:
        if isinstance(a, SendControl) and isinstance(decode(a.payload), Rrep):
            out.append((decode(a.payload), a.next_hop) + ((a.ttl,) if with_ttl else ()))
    return out


def relay_whose_reverse_route_expired(params):
    """Node 5 forwarded an RREQ of node 0 (for node 9) heard from neighbour 3 at 0 s; at
    10 s its reverse route to 0 (via 3) has expired but is not yet deleted (DELETE_PERIOD
    15 s), and the RREP for it arrives from neighbour 7."""
    r = AodvRouter(5, params)
    rx(r, 0.0, Rreq(rreq_id=1, dest=9, dest_seq=0, orig=0, orig_seq=2, hop_count=1), 3)
    now = 10.0
    rev = r.routes.get(0, now)
    assert rev is not None and rev.next_hop == 3 and not rev.is_valid(now)
    rrep = Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=1)
    return r, now, rx(r, now, rrep, 7)


def test_rfc_default_drops_an_rrep_whose_reverse_route_is_invalid() -> None:
    _, _, actions = relay_whose_reverse_route_expired(AodvParams())
    assert rreps(actions) == []


def test_ns3_forwards_it_to_the_next_hop_and_leaves_the_entry_invalid() -> None:
    r, now, actions = relay_whose_reverse_route_expired(
        AodvParams(rrep_via_invalid_reverse_route=True)
    )
    ((out, next_hop),) = rreps(actions)
    assert next_hop == 3  # toOrigin.GetNextHop()
    assert (out.dest, out.orig, out.hop_count) == (9, 0, 2)
    rev = r.routes.get(0, now)
    assert rev.state is RouteState.INVALID  # flag unchanged
    assert rev.lifetime_s >= now + ART  # max(ActiveRouteTimeout, GetLifeTime())
    assert r.routes.valid(0, now) is None


def test_ns3_drops_it_while_the_relay_itself_searches_for_the_originator() -> None:
    # IN_SEARCH: node 5 started its own discovery for node 0 (data for 0 arrived)
    params = AodvParams(rrep_via_invalid_reverse_route=True)
    r = AodvRouter(5, params)
    rx(r, 0.0, Rreq(rreq_id=1, dest=9, dest_seq=0, orig=0, orig_seq=2, hop_count=1), 3)
    r.handle(9.9, AppSend(DataPacket(uid=1, src=5, dst=0, size_bytes=64, created_s=9.9)))
    assert 0 in r.discoveries
    rrep = Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=1)
    assert rreps(rx(r, 10.0, rrep, 7)) == []


def test_no_entry_at_all_drops_it_in_both() -> None:
    for params in (AodvParams(), AodvParams(rrep_via_invalid_reverse_route=True)):
        r = AodvRouter(5, params)
        rrep = Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=1)
        assert rreps(rx(r, 10.0, rrep, 7)) == []


def test_switch_is_one_of_the_ns3_departures_and_off_by_default() -> None:
    assert AodvParams().rrep_via_invalid_reverse_route is False
    assert NS3_AODV_SWITCHES["rrep_via_invalid_reverse_route"] is True


def relay_with_valid_reverse_route(params, rrep_ttl):
    """Node 5 forwarded node 0's RREQ (3 hops from 0, heard from 3) at 0 s; the RREP comes
    back from 7 at 0.1 s with IP TTL ``rrep_ttl``."""
    r = AodvRouter(5, params)
    rx(r, 0.0, Rreq(rreq_id=1, dest=9, dest_seq=0, orig=0, orig_seq=2, hop_count=2), 3)
    rrep = Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=1)
    return rreps(rx(r, 0.1, rrep, 7, ttl=rrep_ttl), with_ttl=True)


def test_ns3_forwards_with_the_received_ttl_minus_one_and_drops_below_2() -> None:
    ns3 = AodvParams(rrep_via_invalid_reverse_route=True)
    assert [t for _, _, t in relay_with_valid_reverse_route(ns3, 9)] == [8]
    assert [t for _, _, t in relay_with_valid_reverse_route(ns3, 2)] == [1]
    assert relay_with_valid_reverse_route(ns3, 1) == []
    # default: the TTL is the reverse route's hop count (3), whatever the RREP came with
    assert [t for _, _, t in relay_with_valid_reverse_route(AodvParams(), 1)] == [3]
