"""The opt-in AodvParams switches that reproduce ns-3 3.44's AODV (docs/ns3-validation.md):
``link_failure_scope = "neighbour-list"``, ``hello_deferral = "after-rreq"``,
``hello_start_spread_s`` and ``control_unicast = "via-route"``.

Each test states the ns-3 behaviour it checks, as read in 3.44's ``aodv-neighbor.cc`` and
``aodv-routing-protocol.cc``, against the RFC 3561 default on the same events.
"""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from ugvnet.cli.app import main
from ugvnet.routing.aodv.messages import Rerr, Rrep, RrepAck, Rreq, decode, encode, make_hello
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import (
    BROADCAST,
    AppSend,
    ControlReceived,
    DataPacket,
    DataReceived,
    Drop,
    DropReason,
    LinkFailure,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)

NS3_LIST = AodvParams(link_failure_scope="neighbour-list")


def pkt(uid=0, src=0, dst=9):
    return DataPacket(uid=uid, src=src, dst=dst, size_bytes=512, created_s=0.0, ttl=64)


def rx(router, now, msg, sender, ttl=1):
    return router.handle(now, ControlReceived(encode(msg), sender, ttl))


def controls(actions, kind):
    """Decoded control messages of type ``kind`` among ``actions``."""
    messages = (decode(a.payload) for a in actions if isinstance(a, SendControl))
    return [m for m in messages if isinstance(m, kind)]


def data_sent(actions):
    return [a for a in actions if isinstance(a, SendData)]


def source_with_route_via_1(params):
    """Node 0 with a route to 9 via 1 learnt from an RREP only (1 sent no Hello, no
    RREQ); then its own data packet 1 goes out towards 9 at t = 1 s."""
    r = AodvRouter(0, params)
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    (send,) = data_sent(r.handle(1.0, AppSend(pkt(uid=1))))
    assert send.next_hop == 1
    return r, send


# ----------------------------------------------------------------------------- link failures
def test_rfc_default_breaks_on_any_link_failure_and_keeps_the_packet() -> None:
    """§6.11 case (i): the route through the failed next hop is invalidated; the source
    buffers the packet and discovers a new route."""
    r, send = source_with_route_via_1(AodvParams())
    out = r.handle(1.1, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 1.1) is None
    assert controls(out, Rreq) and not [a for a in out if isinstance(a, Drop)]


def test_unlisted_next_hop_failure_changes_nothing_and_drops_the_packet() -> None:
    """ns-3's ``Neighbors::ProcessTxError`` closes only an entry of its neighbour list; an
    RREP and the source's own data (``RouteOutput``) list nobody. The route survives, the
    packet is lost, and the next packet goes to the same next hop (finding 1)."""
    r, send = source_with_route_via_1(NS3_LIST)
    out = r.handle(1.1, LinkFailure(1, packet=send.packet))
    assert out == [Drop(send.packet, DropReason.LINK_BREAK)]
    assert r.routes.valid(9, 1.1).next_hop == 1
    for k in range(2, 6):  # still sent to 1, failure after failure
        (again,) = data_sent(r.handle(k, AppSend(pkt(uid=k))))
        assert again.next_hop == 1
        assert r.handle(k + 0.1, LinkFailure(1, packet=again.packet)) == [
            Drop(again.packet, DropReason.LINK_BREAK)
        ]
    # the source's data kept the route alive past its RREP lifetime (6 s)
    assert r.routes.valid(9, 7.5) is not None


def test_next_hop_listed_by_a_hello_is_lost_on_failure() -> None:
    """``ProcessHello`` lists the neighbour for ALLOWED_HELLO_LOSS * HELLO_INTERVAL; a
    failure then closes it (``SendRerrWhenBreaksLinkToNextHop``: routes invalidated)."""
    r = AodvRouter(0, NS3_LIST)
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    rx(r, 0.5, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
    (send,) = data_sent(r.handle(1.0, AppSend(pkt(uid=1))))
    out = r.handle(1.1, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 1.1) is None and r.routes.valid(1, 1.1) is None
    assert Drop(send.packet, DropReason.LINK_BREAK) in out
    assert not controls(out, Rreq)  # ns-3 too: the next packet starts the discovery


def purge(router, now):
    """Fire the router's ns-3 purge timer at ``now``; the time of its next expiry."""
    out = router.handle(now, TimerExpired(("ns3_purge",)))
    (t,) = [a.at_s for a in out if isinstance(a, SetTimer) and a.key == ("ns3_purge",)]
    return t


def test_listing_outlives_its_expiry_until_the_next_purge() -> None:
    """ns-3's ``Neighbors::Purge`` runs on a timer of HELLO_INTERVAL (restarted by each
    purge), on a new entry and on a MAC failure; only then does an expired entry become a
    link break. A Hello at 0.5 s lists node 1 until 2.5 s; a route learnt from it at
    2.55 s still ends at the purge of 3.5 s, not when the entry expired."""
    r = AodvRouter(0, NS3_LIST)
    out = rx(r, 0.5, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
    assert [a for a in out if isinstance(a, SetTimer)] == [SetTimer(("ns3_purge",), 1.5)]
    assert purge(r, 1.5) == pytest.approx(2.5)
    assert purge(r, 2.5) == pytest.approx(3.5)  # expires at 2.5 s: not yet past
    rx(r, 2.55, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    assert 1 in r.neighbour_table and r.routes.valid(9, 2.6).next_hop == 1
    purge(r, 3.5)
    assert 1 not in r.neighbour_table and r.routes.valid(9, 3.5) is None


def test_failure_towards_an_expired_unpurged_entry_breaks_the_link() -> None:
    """``ProcessTxError`` matches the entries still in the list, expired or not."""
    r = AodvRouter(0, NS3_LIST)
    rx(r, 0.5, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
    rx(r, 2.55, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    (send,) = data_sent(r.handle(2.6, AppSend(pkt(uid=1))))
    r.handle(2.7, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 2.7) is None


def test_a_route_learnt_after_the_purge_survives_failures() -> None:
    r = AodvRouter(0, NS3_LIST)
    rx(r, 0.5, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
    purge(r, 2.6)
    assert 1 not in r.neighbour_table
    rx(r, 2.7, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    (send,) = data_sent(r.handle(2.8, AppSend(pkt(uid=1))))
    r.handle(2.9, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 2.9).next_hop == 1


@pytest.mark.parametrize(("scope", "expires_s"), [("any", 3.5), ("neighbour-list", 4.5)])
def test_an_rrep_extends_the_rfc_table_and_ns3s_list_differently(scope, expires_s) -> None:
    """§6.9 (ugvnet): any packet from a known neighbour refreshes it for the Hello
    lifetime (1.5 + 2 s). ns-3's ``RecvReply`` does not call ``Neighbors::Update``, but the
    RREP is a unicast datagram for this node, and ``RouteInput``'s local delivery lists the
    next hop of the valid route to its IP source (the Hello's one-hop route to 1) for
    ACTIVE_ROUTE_TIMEOUT: 1.5 + 3 s."""
    r = AodvRouter(0, AodvParams(link_failure_scope=scope))
    rx(r, 0.5, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
    rx(r, 1.5, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    assert r.neighbour_table.expires_at(1) == pytest.approx(expires_s)


def test_first_rreq_lists_its_sender_but_a_duplicate_does_not() -> None:
    """``RecvRequest`` calls ``m_nb.Update`` (ALLOWED_HELLO_LOSS * HELLO_INTERVAL, 2 s)
    after its duplicate check."""
    first = AodvRouter(2, NS3_LIST)
    rreq = Rreq(1, 9, 0, 0, 1, hop_count=0, unknown_seq=True)
    rx(first, 0.0, rreq, sender=1, ttl=5)  # first copy, from 1
    assert first.neighbour_table.expires_at(1) == pytest.approx(2.0)

    dup = AodvRouter(2, NS3_LIST)
    rx(dup, 0.0, rreq, sender=3, ttl=5)  # first copy from 3; the copy from 1 is a duplicate
    rx(dup, 0.01, rreq, sender=1, ttl=5)
    assert 1 not in dup.neighbour_table and 3 in dup.neighbour_table


def route_via_1_after_a_duplicate_rreq(params):
    """Node 0 hears an RREQ first from 3, then its duplicate from 1 (no listing, but §6.5
    or ns-3's ``UpdateRouteToNeighbor`` leaves a valid one-hop route to 1), then an RREP
    forwarded by 1 makes the route to 9 go through 1."""
    r = AodvRouter(0, params)
    rreq = Rreq(1, 8, 0, 5, 1, hop_count=1, unknown_seq=True)
    rx(r, 0.0, rreq, sender=3, ttl=5)
    rx(r, 0.01, rreq, sender=1, ttl=5)
    assert 1 not in r.neighbour_table and r.routes.valid(1, 0.01) is not None
    rx(r, 0.1, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    return r


@pytest.mark.parametrize("update", ["rfc", "every-message"])
def test_an_rrep_from_a_neighbour_with_a_valid_route_lists_it(update) -> None:
    """ns-3 3.44 sends an RREP as a UDP datagram to the next hop's address, so it reaches
    ``RouteInput``'s unicast local delivery, which calls ``m_nb.Update`` for the next hop
    of the valid route to the datagram's source (the neighbour itself) for
    ACTIVE_ROUTE_TIMEOUT (3 s): a MAC failure towards it within 3 s closes it and the
    routes through it."""
    r = route_via_1_after_a_duplicate_rreq(
        AodvParams(link_failure_scope="neighbour-list", neighbour_route_update=update)
    )
    assert r.neighbour_table.expires_at(1) == pytest.approx(0.1 + 3.0)
    (send,) = data_sent(r.handle(3.0, AppSend(pkt(uid=1))))
    assert send.next_hop == 1
    r.handle(3.05, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 3.05) is None


def test_the_route_to_the_sender_is_looked_up_before_the_message_updates_it() -> None:
    """``RouteInput`` runs before ``RecvAodv``'s ``UpdateRouteToNeighbor``: an RREP from a
    neighbour with no valid route entry lists nobody, although the message leaves a valid
    one-hop route to it; the source then stays on it through MAC failures."""
    r = AodvRouter(
        0, AodvParams(link_failure_scope="neighbour-list", neighbour_route_update="every-message")
    )
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    assert 1 not in r.neighbour_table and r.routes.valid(1, 0.0) is not None
    (send,) = data_sent(r.handle(1.0, AppSend(pkt(uid=1))))
    r.handle(1.1, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 1.1).next_hop == 1


def test_an_rrep_ack_lists_its_sender_but_a_hello_does_so_only_for_its_lifetime() -> None:
    """An RREP-ACK is unicast too (``SendReplyAck``), so ``RouteInput`` lists its sender
    for ACTIVE_ROUTE_TIMEOUT; a Hello is broadcast and lists it only through
    ``ProcessHello``, for ALLOWED_HELLO_LOSS * HELLO_INTERVAL (2 s)."""
    r = AodvRouter(0, NS3_LIST)
    rx(r, 0.0, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
    assert r.neighbour_table.expires_at(1) == pytest.approx(2.0)
    rx(r, 1.0, RrepAck(), sender=1)  # the Hello's one-hop route to 1 is valid until 2 s
    assert r.neighbour_table.expires_at(1) == pytest.approx(4.0)


def test_rfc_table_is_unchanged_by_the_ns3_listing() -> None:
    """The default (§6.9 table, ``link_failure_scope = "any"``) refreshes a known
    neighbour for the Hello lifetime on any packet; the RREP scenario above breaks the
    route on the failure as §6.11 case (i) requires, listing or not."""
    r = route_via_1_after_a_duplicate_rreq(AodvParams())
    (send,) = data_sent(r.handle(1.0, AppSend(pkt(uid=1))))
    r.handle(1.05, LinkFailure(1, packet=send.packet))
    assert r.routes.valid(9, 1.05) is None


def relay_with_routes():
    """Node 2 with a route to 9 via 3 and to 0 via 1, both from RREPs (nobody listed)."""
    r = AodvRouter(2, NS3_LIST)
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=2, lifetime_ms=9000, hop_count=1), sender=3)
    rx(r, 0.0, Rrep(dest=0, dest_seq=1, orig=2, lifetime_ms=9000, hop_count=1), sender=1)
    return r


def test_forwarded_data_lists_both_neighbours_for_active_route_timeout() -> None:
    """``Forwarding`` lists the next hop and the next hop towards the source for
    ACTIVE_ROUTE_TIMEOUT (3 s): a failure at 3.9 s towards either closes it."""
    r = relay_with_routes()
    (fwd,) = data_sent(r.handle(1.0, DataReceived(pkt(uid=1, src=0, dst=9), sender=1)))
    assert fwd.next_hop == 3
    for n in (1, 3):
        assert r.neighbour_table.expires_at(n) == pytest.approx(4.0)
    r.handle(3.9, LinkFailure(3, packet=fwd.packet))
    assert r.routes.valid(9, 3.9) is None and r.routes.valid(0, 3.9) is not None
    r.handle(3.9, LinkFailure(1, payload=b"\x00"))
    assert r.routes.valid(0, 3.9) is None


def test_expiry_of_a_listing_made_by_forwarding_breaks_the_link() -> None:
    """ns-3's ``Purge`` closes an expired entry with the link-failure callback
    (``SendRerrWhenBreaksLinkToNextHop``), whoever made the entry: with no more data and
    no Hello, the route through the next hop ends at the first purge after its listing
    expired (4 s), long before the route's own lifetime (9 s)."""
    r = relay_with_routes()
    r.handle(1.0, DataReceived(pkt(uid=1, src=0, dst=9), sender=1))
    assert [purge(r, t) for t in (2.0, 3.0, 4.0)] == pytest.approx([3.0, 4.0, 5.0])
    assert r.routes.valid(9, 4.0) is not None
    r.handle(5.0, TimerExpired(("ns3_purge",)))
    assert r.routes.valid(9, 5.0) is None and r.routes.valid(0, 5.0) is None


def test_delivered_data_lists_the_next_hop_towards_the_source() -> None:
    """``RouteInput``'s local delivery lists the next hop of the valid route to the
    source; the neighbour the packet came from is not listed as such."""
    r = AodvRouter(9, NS3_LIST)
    rx(r, 0.0, Rrep(dest=0, dest_seq=1, orig=9, lifetime_ms=9000, hop_count=2), sender=4)
    r.handle(1.0, DataReceived(pkt(uid=1, src=0, dst=9), sender=5))
    r.handle(1.5, LinkFailure(5, payload=b"\x00"))
    assert r.routes.valid(0, 1.5) is not None
    r.handle(1.6, LinkFailure(4, payload=b"\x00"))
    assert r.routes.valid(0, 1.6) is None


def test_failed_rrep_blacklists_only_by_default() -> None:
    """ugvnet (§6.8 with link-layer feedback) blacklists a next hop an RREP could not
    reach; ns-3 blacklists only when an RREP-ACK times out."""
    for params, blacklisted in ((AodvParams(), True), (NS3_LIST, False)):
        r = AodvRouter(2, params)
        rrep = Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1)
        r.handle(0.0, LinkFailure(1, payload=encode(rrep)))
        assert (1 in r.blacklist) is blacklisted


# ----------------------------------------------------------------------------- Hello timing
def hellos(actions):
    return controls(actions, Rrep)


def hello_timer(actions):
    (t,) = [a for a in actions if isinstance(a, SetTimer) and a.key == ("hello",)]
    return t.at_s


def test_rfc_hello_timer_skips_one_interval_after_a_broadcast() -> None:
    r = AodvRouter(0, AodvParams(hello_mode="all"))
    r.handle(0.5, AppSend(pkt()))  # an RREQ at 0.5 s
    out = r.handle(1.0, TimerExpired(("hello",)))
    assert hellos(out) == [] and hello_timer(out) == 2.0
    assert len(hellos(r.handle(2.0, TimerExpired(("hello",))))) == 1


def test_after_rreq_hello_comes_one_interval_after_the_rreq() -> None:
    """ns-3's ``HelloTimerExpire``: an RREQ since the last expiry (``m_lastBcastTime``)
    cancels the Hello and re-arms the timer for HELLO_INTERVAL - (now - m_lastBcastTime),
    i.e. 1.5 s here; the Hello then goes out and the timer keeps that phase."""
    r = AodvRouter(0, AodvParams(hello_mode="all", hello_deferral="after-rreq"))
    first = r.handle(0.0, TimerExpired(("hello",)))
    assert len(hellos(first)) == 1 and hello_timer(first) == 1.0
    r.handle(0.5, AppSend(pkt()))  # an RREQ at 0.5 s
    out = r.handle(1.0, TimerExpired(("hello",)))
    assert hellos(out) == [] and hello_timer(out) == pytest.approx(1.5)
    out = r.handle(1.5, TimerExpired(("hello",)))
    assert len(hellos(out)) == 1 and hello_timer(out) == pytest.approx(2.5)


def test_after_rreq_an_rreq_before_the_previous_expiry_does_not_defer() -> None:
    """ns-3 resets ``m_lastBcastTime`` at every expiry: only RREQs after the previous
    expiry count, even when less than HELLO_INTERVAL ago (RFC: any in the last interval)."""
    p_ns3 = AodvParams(hello_mode="all", hello_deferral="after-rreq")
    r = AodvRouter(0, p_ns3)
    r.handle(0.5, AppSend(pkt()))  # RREQ at 0.5 s
    assert hellos(r.handle(1.0, TimerExpired(("hello",)))) == []  # deferred to 1.5 s
    # at 1.5 s the RREQ of 0.5 s is 1.0 s old; nothing since 1.0 s: a Hello
    assert len(hellos(r.handle(1.5, TimerExpired(("hello",))))) == 1
    r2 = AodvRouter(0, p_ns3)
    r2.handle(0.9, AppSend(pkt()))  # RREQ at 0.9 s, just before an expiry at 1.0 s
    out = r2.handle(1.0, TimerExpired(("hello",)))
    assert hellos(out) == [] and hello_timer(out) == pytest.approx(1.9)
    assert len(hellos(r2.handle(1.9, TimerExpired(("hello",))))) == 1  # 1.0 s after


def test_rerr_broadcast_defers_the_hello_only_by_default() -> None:
    """ns-3 sets ``m_lastBcastTime`` only in ``SendRequest`` and ``RecvRequest``; a
    broadcast RERR does not defer its Hello. §6.9 counts any broadcast."""
    for params, sends in (
        (AodvParams(hello_mode="all"), False),
        (AodvParams(hello_mode="all", hello_deferral="after-rreq"), True),
    ):
        r = AodvRouter(0, params)
        r.handle(0.0, TimerExpired(("hello",)))
        # routes to 8 and 9 via 1 with precursors 5 and 6: a RERR to both is a broadcast
        for dest, pre in ((8, 5), (9, 6)):
            rx(r, 0.1, Rrep(dest=dest, dest_seq=1, orig=0, lifetime_ms=9000, hop_count=1), 1)
            r.routes.add_precursor(r.routes.valid(dest, 0.1), pre)
        out = r.handle(0.5, LinkFailure(1, payload=b"\x00"))
        (rerr,) = [a for a in out if isinstance(a, SendControl)]
        assert isinstance(decode(rerr.payload), Rerr) and rerr.next_hop == BROADCAST
        assert bool(hellos(r.handle(1.0, TimerExpired(("hello",))))) is sends


@pytest.mark.parametrize("spread", [0.0, 0.1])
def test_hello_start_spread(spread) -> None:
    """``hello_start_spread_s``: node i's first Hello at frac(i * 0.618...) * spread (ns-3's
    ``DoInitialize``: a whole number of ms in 0..100); 0 s: every node at its start."""
    firsts = []
    for i in range(100):
        r = AodvRouter(i, AodvParams(hello_mode="all", hello_start_spread_s=spread))
        firsts.append(hello_timer(r.start(5.0)) - 5.0)
    if spread == 0.0:
        assert set(firsts) == {0.0}
    else:
        assert all(0.0 <= f < spread for f in firsts)
        counts = [sum(1 for f in firsts if k * 0.01 <= f < (k + 1) * 0.01) for k in range(10)]
        assert min(counts) >= 9 and max(counts) <= 11  # about 10 nodes per 10 ms


# ----------------------------------------------------------------------------- control unicasts
VIA_ROUTE = AodvParams(control_unicast="via-route")


def rreq_for(actions, dest):
    return [m for m in controls(actions, Rreq) if m.dest == dest]


def relay_whose_next_hop_towards_0_has_no_route(params):
    """Node 2 holds a reverse route to 0 via 1 (from an RREQ at 0 s, lifetime 5.6 s -
    2 * 40 ms), but its one-hop entry for node 1 ends with ACTIVE_ROUTE_TIMEOUT (3 s).
    At 3.5 s an RREP for 9 comes from 3 and must be forwarded to 1."""
    r = AodvRouter(2, params)
    rx(r, 0.0, Rreq(1, 9, 0, 0, 1, hop_count=0, unknown_seq=True), sender=1, ttl=5)
    assert r.routes.valid(0, 3.5).next_hop == 1 and r.routes.valid(1, 3.5) is None
    out = rx(r, 3.5, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=1), 3)
    return r, out


def test_rrep_goes_to_the_next_hop_directly_by_default() -> None:
    """§6.7: the RREP is forwarded to the next hop towards the originator."""
    _, out = relay_whose_next_hop_towards_0_has_no_route(AodvParams())
    ((fwd, a),) = [(m, a) for a in out if isinstance(a, SendControl) for m in [decode(a.payload)]]
    assert isinstance(fwd, Rrep) and a.next_hop == 1 and fwd.hop_count == 2


def test_via_route_rrep_waits_for_a_route_to_the_next_hop() -> None:
    """ns-3's AODV sends the RREP through a socket: ``RouteOutput`` finds no valid route to
    the neighbour's address, the packet is deferred and ``SendRequest`` asks for the
    neighbour; the RREP goes out once a route to it exists (here: its Hello)."""
    r, out = relay_whose_next_hop_towards_0_has_no_route(VIA_ROUTE)
    assert controls(out, Rrep) == [] and len(rreq_for(out, 1)) == 1
    later = rx(r, 3.6, make_hello(1, seq=2, lifetime_ms=2000), sender=1)
    (fwd,) = [a for a in later if isinstance(a, SendControl)]
    assert fwd.next_hop == 1 and decode(fwd.payload).dest == 9
    assert decode(fwd.payload).hop_count == 2 and 1 not in r.discoveries


def test_via_route_message_is_dropped_when_the_discovery_fails() -> None:
    r, out = relay_whose_next_hop_towards_0_has_no_route(VIA_ROUTE)
    now = 3.5
    while disc := [a for a in out if isinstance(a, SetTimer) and a.key == ("discovery", 1)]:
        now = disc[0].at_s
        out = r.handle(now, TimerExpired(("discovery", 1)))
    assert 1 not in r.discoveries
    # a route to 1 appearing later sends nothing that waited
    later = rx(r, now + 1.0, make_hello(1, seq=2, lifetime_ms=2000), sender=1)
    assert controls(later, Rrep) == []


def relay_with_precursor_1_for_9(params):
    """Node 2 relays for 9 (next hop 3) with node 1 as the single precursor; its one-hop
    entry for node 1 (from the RREQ at 0 s) lasts ACTIVE_ROUTE_TIMEOUT (3 s)."""
    r = AodvRouter(2, params)
    rx(r, 0.0, Rreq(1, 9, 0, 0, 1, hop_count=0, unknown_seq=True), sender=1, ttl=5)
    rx(r, 0.1, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=1), 3)
    assert r.routes.valid(9, 0.1).precursors == {1}
    return r


def rerrs_to(actions):
    return [
        a.next_hop
        for a in actions
        if isinstance(a, SendControl) and isinstance(decode(a.payload), Rerr)
    ]


@pytest.mark.parametrize(("params", "sent"), [(AodvParams(), [1]), (VIA_ROUTE, [])])
def test_unicast_rerr_to_a_precursor_without_a_route(params, sent) -> None:
    """A RERR for a single precursor (§6.11: unicast) whose one-hop entry has expired:
    sent directly by default. With ``via-route`` nothing is sent and nothing discovered:
    ns-3's ``SendRerrMessage`` unicasts only ``if (m_routingTable.LookupValidRoute
    (precursors.front(), toPrecursor))`` and otherwise returns."""
    r = relay_with_precursor_1_for_9(params)
    assert r.routes.valid(1, 3.5) is None
    out = r.handle(3.5, LinkFailure(3, payload=b"\x00"))
    assert rerrs_to(out) == sent and not rreq_for(out, 1)


def test_via_route_rerr_looks_up_its_route_when_it_leaves() -> None:
    """ns-3's ``SendRerrMessage`` schedules the unicast after a 0..10 ms jitter; the socket
    then passes ``RouteOutput``. Here the RERR leaves at the end of the event (a timer at
    the same instant): with the route to the precursor still valid then, it goes out; if
    another event of that instant invalidated it, the RERR waits for a discovery."""
    r = relay_with_precursor_1_for_9(VIA_ROUTE)
    out = r.handle(1.0, LinkFailure(3, payload=b"\x00"))
    assert rerrs_to(out) == [] and SetTimer(("rerr_later", 1), 1.0) in out
    assert rerrs_to(r.handle(1.0, TimerExpired(("rerr_later", 1)))) == [1]

    r = relay_with_precursor_1_for_9(VIA_ROUTE)
    r.handle(1.0, LinkFailure(3, payload=b"\x00"))
    r.handle(1.0, LinkFailure(1, payload=b"\x00"))  # the same instant: 1 is lost too
    out = r.handle(1.0, TimerExpired(("rerr_later", 1)))
    assert rerrs_to(out) == [] and len(rreq_for(out, 1)) == 1


def test_via_route_sends_at_once_with_a_valid_route() -> None:
    r = AodvRouter(2, VIA_ROUTE)
    rx(r, 0.0, Rreq(1, 9, 0, 0, 1, hop_count=0, unknown_seq=True), sender=1, ttl=5)
    out = rx(r, 0.5, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=1), 3)
    ((fwd, a),) = [(m, a) for a in out if isinstance(a, SendControl) for m in [decode(a.payload)]]
    assert isinstance(fwd, Rrep) and a.next_hop == 1 and not rreq_for(out, 1)


# ----------------------------------------------------------------------------- bad values
def test_bad_switch_values_are_rejected() -> None:
    with pytest.raises(ValidationError):
        AodvParams(link_failure_scope="hello-only")
    with pytest.raises(ValidationError):
        AodvParams(hello_deferral="sometimes")
    with pytest.raises(ValidationError):
        AodvParams(control_unicast="ip")
    with pytest.raises(ValidationError, match="hello_start_spread_s"):
        AodvParams(hello_start_spread_s=1.5)
    with pytest.raises(ValidationError):
        AodvParams(hello_start_spread_s=-0.1)
    with pytest.raises(ValidationError, match="hello_suppressed_by_broadcast"):
        AodvParams(hello_deferral="after-rreq", hello_suppressed_by_broadcast=False)


@pytest.mark.parametrize(
    ("toml", "field"),
    [
        ('link_failure_scope = "hello-only"\n', "link_failure_scope"),
        ('hello_deferral = "after-rreq"\nhello_suppressed_by_broadcast = false\n', "params"),
    ],
)
def test_bad_switch_values_give_one_line_and_status_2(tmp_path, capsys, toml, field) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[protocol.params]\n" + toml)
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in err


def test_an_rrep_from_a_neighbour_closed_by_the_purge_lists_nobody() -> None:
    """An ns-3 episode (docs/ns3-validation.md item 14, seed 10): a Hello lists 63 until
    2 s after it; a MAC drop towards another node restarts the purge timer; the purge
    after 63's expiry closes it and invalidates its one-hop entry
    (``SendRerrWhenBreaksLinkToNextHop``); later messages from 63 leave that entry
    invalid (``UpdateRouteToNeighbor``), so its RREP lists nobody in ``RouteInput`` and the
    source stays on 63 through the failure."""
    r = AodvRouter(
        24, AodvParams(link_failure_scope="neighbour-list", neighbour_route_update="every-message")
    )
    rx(r, 27.774, make_hello(63, seq=1, lifetime_ms=2000), sender=63)
    r.handle(29.03, LinkFailure(62, payload=b"\x00"))  # purges: 63 not expired yet
    assert purge(r, 30.03) == pytest.approx(31.03)
    assert 63 not in r.neighbour_table and r.routes.valid(63, 30.03) is None
    rx(r, 30.267, Rrep(dest=1, dest_seq=0, orig=24, lifetime_ms=6000, hop_count=5), sender=63)
    assert 63 not in r.neighbour_table and r.routes.valid(63, 30.267) is None
    (send,) = data_sent(r.handle(30.5, AppSend(pkt(uid=118, src=24, dst=1))))
    assert send.next_hop == 63
    r.handle(30.549, LinkFailure(63, packet=send.packet))
    assert r.routes.valid(1, 30.549).next_hop == 63


def unlisted_source_with_route_via_1():
    """Node 0 with a route to 9 via 1 from an RREP that 1 sent before 0 had a route to 1
    (so the RREP listed nobody, item 14) and a valid one-hop route to 1 it left."""
    r = AodvRouter(
        0, AodvParams(link_failure_scope="neighbour-list", neighbour_route_update="every-message")
    )
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    assert 1 not in r.neighbour_table and r.routes.valid(1, 0.0) is not None
    return r


@pytest.mark.parametrize("unicast", [True, False])
def test_a_unicast_rerr_lists_its_sender_and_a_broadcast_one_does_not(unicast) -> None:
    """ns-3 3.44 sends a RERR for a single precursor, or for a packet it cannot forward
    when it has a valid route back to the packet's source, with ``socket->SendTo`` to that
    neighbour's address (``SendRerrMessage``, ``SendRerrWhenNoRouteToForward``); such a
    datagram takes ``RouteInput``'s unicast local delivery, which lists the next hop of the
    valid route to its IP source, the sender, for ACTIVE_ROUTE_TIMEOUT. A RERR broadcast to
    several precursors takes the broadcast branch, which lists nobody; with the sender
    unlisted, a MAC failure towards it changes nothing."""
    r = unlisted_source_with_route_via_1()
    rerr = Rerr(((7, 3),))  # about a destination this node does not route through 1
    r.handle(0.5, ControlReceived(encode(rerr), 1, 1, unicast))
    assert (1 in r.neighbour_table) is unicast
    if unicast:
        assert r.neighbour_table.expires_at(1) == pytest.approx(0.5 + 3.0)
    (send,) = data_sent(r.handle(1.0, AppSend(pkt(uid=1))))
    assert send.next_hop == 1
    r.handle(1.05, LinkFailure(1, packet=send.packet))
    assert (r.routes.valid(9, 1.05) is None) is unicast


def test_a_unicast_rerr_lists_its_sender_and_still_invalidates_what_it_reports() -> None:
    """``RouteInput`` lists, then ``RecvError`` processes: a unicast RERR from 1 reporting
    9 lists 1 (its one-hop route stays valid) and invalidates the route to 9 through 1."""
    r = unlisted_source_with_route_via_1()
    r.handle(0.5, ControlReceived(encode(Rerr(((9, 2),))), 1, 1, True))
    assert r.neighbour_table.expires_at(1) == pytest.approx(3.5)
    assert r.routes.valid(9, 0.5) is None and r.routes.valid(1, 0.5) is not None


def test_rfc_table_ignores_whether_a_rerr_came_unicast() -> None:
    """The default §6.9 table refreshes a known neighbour on any packet alike."""
    tables = []
    for unicast in (True, False):
        r = AodvRouter(0, AodvParams())
        rx(r, 0.0, make_hello(1, seq=1, lifetime_ms=2000), sender=1)
        r.handle(1.0, ControlReceived(encode(Rerr(((7, 3),))), 1, 1, unicast))
        tables.append(r.neighbour_table.expires_at(1))
    assert tables[0] == tables[1]
