"""The opt-in AodvParams switches ``neighbour_route_update = "every-message"`` and
``rrep_ack_for_neighbour`` (docs/ns3-validation.md, item 10).

Each test states what ns-3 3.44's ``aodv-routing-protocol.cc`` does, as read there:
``RecvAodv`` calls ``UpdateRouteToNeighbor(sender, receiver)`` for every AODV message
before it looks at the type. That function makes a new entry (valid, no valid sequence
number, hop count 1, lifetime ACTIVE_ROUTE_TIMEOUT) when there is none; for an entry with a
valid sequence number and hop count 1 it only does ``SetLifeTime(max(ActiveRouteTimeout,
GetLifeTime()))``, leaving the flag as it was; any other entry is replaced by a new valid
one-hop entry without a valid sequence number. ``ProcessHello``, ``RecvRequest`` (for a
first RREQ) and ``RecvReplyAck`` set the flag to VALID. ``SendReplyByIntermediateNode``
sets the A flag when ``toDst.GetHop() == 1``. The RFC 3561 default is checked on the same
events.
"""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from ugvnet.routing.aodv.messages import Rerr, Rrep, RrepAck, Rreq, decode, encode, make_hello
from ugvnet.routing.aodv.params import NS3_AODV_SWITCHES, AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.aodv.table import RouteState
from ugvnet.routing.base import ControlReceived, SendControl, SetTimer

NS3 = AodvParams(neighbour_route_update="every-message")
ART = 3.0  # ACTIVE_ROUTE_TIMEOUT (s), the same in both


def rx(router, now, msg, sender, ttl=1):
    return router.handle(now, ControlReceived(encode(msg), sender, ttl))


def sent(actions, kind):
    """(message, next hop) of each control message of type ``kind`` among ``actions``."""
    out = []
    for a in actions:
        if isinstance(a, SendControl):
            m = decode(a.payload)
            if isinstance(m, kind):
                out.append((m, a.next_hop))
    return out


def rrep_from_1(hop_count=1, ack=False):
    """An RREP for destination 9, for originator 0, arriving from neighbour 1."""
    return Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=hop_count, ack_required=ack)


def node0_whose_hello_route_to_1_expired(params):
    """Node 0 heard a Hello of node 1 at 0 s (lifetime 2 s) and nothing more from it; at
    4 s its entry for 1 has a valid sequence number and has expired in both modes."""
    r = AodvRouter(0, params)
    rx(r, 0.0, make_hello(1, seq=3, lifetime_ms=2000), sender=1)
    assert r.routes.valid(1, 4.0) is None and r.routes.get(1, 4.0).valid_seq
    return r


def test_hello_route_lifetime() -> None:
    """ns-3: ``UpdateRouteToNeighbor`` gives the new entry ACTIVE_ROUTE_TIMEOUT, then
    ``ProcessHello`` takes max(ALLOWED_HELLO_LOSS * HELLO_INTERVAL, lifetime): 3 s. §6.9
    (default): the Hello's lifetime, 2 s."""
    for params, until in ((AodvParams(), 2.0), (NS3, ART)):
        r = AodvRouter(0, params)
        rx(r, 0.0, make_hello(1, seq=3, lifetime_ms=2000), sender=1)
        assert r.routes.valid(1, until) is not None
        assert r.routes.valid(1, until + 1e-6) is None


def test_an_rrep_does_not_revive_an_expired_hello_route() -> None:
    """Default (§6.7): the RREP's sender gets a valid one-hop route again. ns-3: the entry is
    one hop with a valid sequence number, so only its lifetime is raised; it stays invalid
    (and a route through node 1 is valid at the same time)."""
    rfc = node0_whose_hello_route_to_1_expired(AodvParams())
    rx(rfc, 4.0, rrep_from_1(), sender=1)
    assert rfc.routes.valid(1, 4.0) is not None

    ns3 = node0_whose_hello_route_to_1_expired(NS3)
    rx(ns3, 4.0, rrep_from_1(), sender=1)
    entry = ns3.routes.get(1, 4.0)
    assert entry.state is not RouteState.VALID and entry.lifetime_s >= 4.0 + ART
    assert ns3.routes.valid(9, 4.0).next_hop == 1


@pytest.mark.parametrize(
    "msg",
    [
        Rerr(((7, 2),)),
        RrepAck(),
        Rrep(dest=9, dest_seq=4, orig=5, lifetime_ms=6000, hop_count=1),
    ],
    ids=["rerr", "rrep-ack", "rrep"],
)
def test_any_message_from_an_unknown_neighbour_makes_a_route_to_it(msg) -> None:
    """ns-3: no entry -> a valid one-hop entry, no valid sequence number, lifetime
    ACTIVE_ROUTE_TIMEOUT, for any message (a RERR or RREP-ACK too: §6 of the RFC makes
    none for these)."""
    r = AodvRouter(0, NS3)
    rx(r, 1.0, msg, sender=1)
    entry = r.routes.valid(1, 1.0 + ART)
    assert entry is not None and entry.hop_count == 1 and not entry.valid_seq
    assert r.routes.valid(1, 1.0 + ART + 1e-6) is None
    if isinstance(msg, Rerr):
        assert AodvRouter(0, AodvParams()).routes.get(1, 1.0) is None  # (nothing yet)
        rfc = AodvRouter(0, AodvParams())
        rx(rfc, 1.0, msg, sender=1)
        assert rfc.routes.get(1, 1.0) is None


def test_a_multi_hop_entry_for_the_sender_becomes_a_one_hop_route() -> None:
    """ns-3: an entry that is not (one hop and valid sequence number) is replaced by a valid
    one-hop entry without a valid sequence number, lifetime max(ACTIVE_ROUTE_TIMEOUT,
    remaining)."""
    r = AodvRouter(0, NS3)
    rx(r, 0.0, Rrep(dest=1, dest_seq=6, orig=0, lifetime_ms=6000, hop_count=1), sender=2)
    assert r.routes.valid(1, 0.0).hop_count == 2
    rx(r, 1.0, Rerr(((7, 2),)), sender=1)
    entry = r.routes.valid(1, 1.0)
    assert (entry.hop_count, entry.next_hop, entry.valid_seq) == (1, 1, False)
    assert entry.lifetime_s == pytest.approx(6.0)  # the 6 s it had, more than 1 s + ART


def test_a_hello_revives_the_entry_with_its_remaining_lifetime() -> None:
    """ns-3's ``ProcessHello``: VALID, lifetime max(2 s, remaining), also for an invalid
    entry, whose remaining lifetime runs to its deletion (DELETE_PERIOD after it expired).
    Default (§6.9): a lost route gets the Hello's 2 s."""
    for params, until in ((AodvParams(), 6.0), (NS3, 3.0 + 15.0)):
        r = node0_whose_hello_route_to_1_expired(params)
        rx(r, 4.0, make_hello(1, seq=4, lifetime_ms=2000), sender=1)
        assert r.routes.valid(1, until) is not None
        assert r.routes.valid(1, until + 1e-6) is None


def test_a_first_rreq_revives_the_entry_for_exactly_active_route_timeout() -> None:
    """ns-3's ``RecvRequest`` (first copy): ``toNeighbor.SetLifeTime(ActiveRouteTimeout)``,
    VALID, no valid sequence number; a duplicate copy changes only the lifetime."""
    r = node0_whose_hello_route_to_1_expired(NS3)
    rx(r, 4.0, Rreq(1, 9, 0, 5, 1, hop_count=2, unknown_seq=True), sender=1, ttl=5)
    entry = r.routes.valid(1, 4.0)
    assert entry is not None and not entry.valid_seq
    assert entry.lifetime_s == pytest.approx(4.0 + ART)  # not the 18 s it had left

    dup = node0_whose_hello_route_to_1_expired(NS3)
    rx(dup, 3.9, Rreq(1, 9, 0, 5, 1, hop_count=2, unknown_seq=True), sender=3, ttl=5)
    rx(dup, 4.0, Rreq(1, 9, 0, 5, 1, hop_count=2, unknown_seq=True), sender=1, ttl=5)
    assert dup.routes.valid(1, 4.0) is None  # a duplicate from 1 revived nothing


def test_the_originator_as_sender_ends_as_ns3_leaves_it() -> None:
    """An RREQ whose originator is the sender: ns-3 sets the reverse route (valid sequence
    number, 5.52 s) and then the neighbour entry over it (no valid sequence number,
    ACTIVE_ROUTE_TIMEOUT); the default keeps the reverse route's values."""
    for params, valid_seq, until in ((AodvParams(), True, 5.52), (NS3, False, ART)):
        r = AodvRouter(0, params)
        rx(r, 1.0, Rreq(1, 9, 0, 1, 5, hop_count=0, unknown_seq=True), sender=1, ttl=5)
        entry = r.routes.valid(1, 1.0)
        assert entry.valid_seq is valid_seq
        assert entry.lifetime_s == pytest.approx(1.0 + until)


def test_an_rrep_ack_marks_the_entry_valid() -> None:
    """ns-3's ``RecvReplyAck``: ``rt.SetFlag(VALID)``; the default leaves the route alone."""
    for params, revived in ((AodvParams(), False), (NS3, True)):
        r = node0_whose_hello_route_to_1_expired(params)
        rx(r, 4.0, RrepAck(), sender=1)
        assert (r.routes.valid(1, 4.0) is not None) is revived


@pytest.mark.parametrize(
    ("params", "acked_at_once"),
    [
        (AodvParams(), True),
        (AodvParams(control_unicast="via-route"), True),
        (AodvParams(control_unicast="via-route", neighbour_route_update="every-message"), False),
    ],
    ids=["rfc", "via-route", "via-route+every-message"],
)
def test_rrep_ack_to_a_neighbour_with_an_invalid_entry(params, acked_at_once) -> None:
    """The trigger of ns-3's RREQs for a neighbour it has just heard: an RREP with the A
    flag comes from node 1, whose Hello entry had expired; ``SendReplyAck`` sends through
    ``RouteOutput``, which finds the entry invalid, so the RREP-ACK is deferred and an
    RREQ for node 1 goes out (``DeferredRouteOutput`` -> ``SendRequest``)."""
    r = node0_whose_hello_route_to_1_expired(params)
    out = rx(r, 4.0, rrep_from_1(ack=True), sender=1)
    acks = sent(out, RrepAck)
    rreqs_for_1 = [m for m, _ in sent(out, Rreq) if m.dest == 1]
    if acked_at_once:
        assert [hop for _, hop in acks] == [1] and not rreqs_for_1
    else:
        assert not acks and len(rreqs_for_1) == 1
        later = rx(r, 4.1, make_hello(1, seq=4, lifetime_ms=2000), sender=1)
        assert [hop for _, hop in sent(later, RrepAck)] == [1]  # went out with the route


# ----------------------------------------------------------------------------- A flag
def node2_with_route_to_9(hops):
    """Node 2 with a valid route to 9 of ``hops`` hops (a Hello of 9, or an RREP via 3),
    asked by an RREQ from 0 that came through 1."""
    params = AodvParams(rrep_ack_for_neighbour=True)
    r = AodvRouter(2, params)
    if hops == 1:
        rx(r, 0.0, make_hello(9, seq=5, lifetime_ms=2000), sender=9)
    else:
        rx(r, 0.0, Rrep(dest=9, dest_seq=5, orig=2, lifetime_ms=6000, hop_count=1), sender=3)
    return r


@pytest.mark.parametrize(("hops", "flag"), [(1, True), (2, False)])
def test_intermediate_reply_for_a_neighbour_asks_for_an_ack(hops, flag) -> None:
    """``SendReplyByIntermediateNode``: ``if (toDst.GetHop() == 1)
    rrepHeader.SetAckRequired(true)``; the timer it prepares is never scheduled, so no
    RREP-ACK wait starts here either."""
    r = node2_with_route_to_9(hops)
    out = rx(r, 0.5, Rreq(1, 9, 5, 0, 1, hop_count=1, gratuitous=False), sender=1, ttl=5)
    ((reply, hop),) = sent(out, Rrep)
    assert hop == 1 and reply.dest == 9 and reply.ack_required is flag
    assert not [a for a in out if isinstance(a, SetTimer) and a.key[0] == "rrep_ack"]


def test_default_intermediate_reply_has_no_a_flag() -> None:
    r = AodvRouter(2, AodvParams())
    rx(r, 0.0, make_hello(9, seq=5, lifetime_ms=2000), sender=9)
    out = rx(r, 0.5, Rreq(1, 9, 5, 0, 1, hop_count=1), sender=1, ttl=5)
    ((reply, _),) = sent(out, Rrep)
    assert not reply.ack_required


def test_switches_are_in_the_ns3_set_and_validated() -> None:
    assert NS3_AODV_SWITCHES["neighbour_route_update"] == "every-message"
    assert NS3_AODV_SWITCHES["rrep_ack_for_neighbour"] is True
    AodvParams(**NS3_AODV_SWITCHES)
    with pytest.raises(ValidationError):
        AodvParams(neighbour_route_update="sometimes")
