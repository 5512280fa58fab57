"""AodvRouter driven directly with events (no simulator): the RFC 3561 behaviours."""

from __future__ import annotations

import pytest
from aodv_harness import Net

from ugvnet.routing.aodv.messages import Rerr, Rrep, RrepAck, Rreq, decode, encode, make_hello
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import (
    BROADCAST,
    AppSend,
    CancelTimer,
    ControlReceived,
    DataPacket,
    DataReceived,
    Deliver,
    Drop,
    DropReason,
    LinkFailure,
    SendControl,
    SendData,
    SetTimer,
    TimerExpired,
)


def sent(actions, kind=None):
    """Decoded (message, SendControl) pairs among ``actions``."""
    out = []
    for a in actions:
        if isinstance(a, SendControl):
            m = decode(a.payload)
            if kind is None or isinstance(m, kind):
                out.append((m, a))
    return out


def timers(actions, tag):
    return [a for a in actions if isinstance(a, SetTimer) and a.key[0] == tag]


def pkt(uid=0, src=0, dst=9, t=0.0, ttl=64):
    return DataPacket(uid=uid, src=src, dst=dst, size_bytes=512, created_s=t, ttl=ttl)


def rx(router, now, msg, sender, ttl=1):
    return router.handle(now, ControlReceived(encode(msg), sender, ttl))


# ----------------------------------------------------------------------------- discovery
def test_expanding_ring_ttls_and_rfc_waits_then_no_route() -> None:
    r = AodvRouter(0)
    actions = r.handle(0.0, AppSend(pkt(uid=1)))
    now, ttls, waits = 0.0, [], []
    while True:
        rreqs = sent(actions, Rreq)
        if not rreqs:
            break
        assert len(rreqs) == 1
        ttls.append(rreqs[0][1].ttl)
        (timer,) = timers(actions, "discovery")
        waits.append(timer.at_s - now)
        now = timer.at_s
        actions = r.handle(now, TimerExpired(timer.key))
    assert ttls == [1, 3, 5, 7, 35, 35, 35]
    # RING_TRAVERSAL_TIME = 2 * 40 ms * (TTL + 2), then NET_TRAVERSAL_TIME * 2^k (§6.3)
    expected_ms = [2 * 40 * (t + 2) for t in (1, 3, 5, 7)] + [2800, 5600, 11200]
    assert [w * 1000 for w in waits] == pytest.approx(expected_ms)
    # every attempt used a fresh RREQ ID and the discovery gave up: buffered data dropped
    drops = [a for a in actions if isinstance(a, Drop)]
    assert [(d.packet.uid, d.reason) for d in drops] == [(1, DropReason.NO_ROUTE)]
    assert r.stats["rreq_sent"] == 7 and r.stats["route_discoveries"] == 1
    assert r.stats["route_discovery_failures"] == 1 and not r.discoveries


def test_each_rreq_has_new_id_and_own_seq_and_unknown_dest_seq() -> None:
    r = AodvRouter(0)
    a1 = r.handle(0.0, AppSend(pkt()))
    ((m1, _),) = sent(a1, Rreq)
    a2 = r.handle(0.24, TimerExpired(("discovery", 9)))
    ((m2, _),) = sent(a2, Rreq)
    assert m2.rreq_id == m1.rreq_id + 1 and m2.orig_seq == m1.orig_seq + 1
    assert m1.unknown_seq and m1.orig == 0 and m1.dest == 9 and m1.hop_count == 0
    assert m1.gratuitous  # G flag by default (ns-3's default)


def test_rediscovery_starts_the_ring_at_last_hop_count_plus_increment() -> None:
    net = Net(5, [(0, 1), (1, 2), (2, 3), (3, 4)])
    net.start()
    net.send(1.0, 0, 4)
    net.run(2.0)
    r0 = net.routers[0]
    assert r0.routes.valid(4, 2.0).hop_count == 4
    r0.handle(2.0, LinkFailure(1))  # route to 4 is invalid now, hop count 4 remembered
    actions = r0.handle(2.1, AppSend(pkt(uid=5, dst=4)))
    ((_, a),) = sent(actions, Rreq)
    assert a.ttl == 4 + 2  # §6.4: Hop Count + TTL_INCREMENT


def test_buffered_data_is_sent_once_the_route_arrives() -> None:
    r = AodvRouter(0)
    r.handle(0.0, AppSend(pkt(uid=1)))
    r.handle(0.1, AppSend(pkt(uid=2)))
    assert r.buffered(9) == 2 and r.stats["route_discoveries"] == 1  # one discovery only
    rrep = Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=2)
    actions = rx(r, 0.2, rrep, sender=5)
    data = [a for a in actions if isinstance(a, SendData)]
    assert [(d.packet.uid, d.next_hop) for d in data] == [(1, 5), (2, 5)]
    assert CancelTimer(("discovery", 9)) in actions and CancelTimer(("buffer", 9)) in actions
    e = r.routes.valid(9, 0.2)
    assert (e.next_hop, e.hop_count, e.dest_seq) == (5, 3, 4)
    assert e.lifetime_s == pytest.approx(max(6.2, 0.2 + 3.0))
    # the source's header: its own visit recorded, no link crossed yet
    assert data[0].packet.visited == (0,) and data[0].packet.hops == 0


def test_buffered_data_times_out_with_buffer_timeout() -> None:
    r = AodvRouter(0, AodvParams(buffer_timeout_s=0.5))
    a = r.handle(0.0, AppSend(pkt(uid=1)))
    r.handle(0.3, AppSend(pkt(uid=2)))
    (bt,) = timers(a, "buffer")
    assert bt.at_s == pytest.approx(0.5)
    out = r.handle(0.5, TimerExpired(bt.key))
    assert [(d.packet.uid, d.reason) for d in out if isinstance(d, Drop)] == [
        (1, DropReason.BUFFER_TIMEOUT)
    ]
    (again,) = timers(out, "buffer")  # the second packet's deadline
    assert again.at_s == pytest.approx(0.8)
    assert r.buffered(9) == 1


def test_buffer_overflow_drops_new_packets() -> None:
    r = AodvRouter(0, AodvParams(buffer_packets=2))
    for uid in range(3):
        out = r.handle(0.0, AppSend(pkt(uid=uid)))
    assert [(d.packet.uid, d.reason) for d in out if isinstance(d, Drop)] == [
        (2, DropReason.BUFFER_OVERFLOW)
    ]


def test_rreq_rate_limit_defers_the_eleventh_origination_to_the_next_second() -> None:
    r = AodvRouter(0)
    sent_at = []
    deferred = None
    for dst in range(1, 12):
        out = r.handle(0.0, AppSend(pkt(uid=dst, dst=dst)))
        if sent(out, Rreq):
            sent_at.append(dst)
        for t in timers(out, "rreq_rate"):
            deferred = t
    assert sent_at == list(range(1, 11))  # RREQ_RATELIMIT = 10 per second
    assert r.stats["rreq_rate_limited"] == 1
    assert deferred is not None and deferred.at_s == pytest.approx(1.0)
    out = r.handle(1.0, TimerExpired(deferred.key))
    ((m, a),) = sent(out, Rreq)
    assert m.dest == 11 and a.ttl == 1
    (t,) = timers(out, "discovery")
    assert t.at_s == pytest.approx(1.24)


# ----------------------------------------------------------------------------- RREQ
def test_duplicate_rreq_is_suppressed_and_first_copy_forwarded() -> None:
    r = AodvRouter(3)
    rreq = Rreq(rreq_id=7, dest=9, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True, hop_count=1)
    first = rx(r, 0.0, rreq, sender=1, ttl=5)
    ((fwd, a),) = sent(first, Rreq)
    assert a.next_hop == BROADCAST and a.ttl == 4 and fwd.hop_count == 2
    second = rx(r, 0.001, rreq, sender=2, ttl=5)  # same (orig, id) from another neighbour
    assert sent(second) == [] and r.stats["rreq_duplicates"] == 1
    # the reverse route still points at the first copy's sender
    assert r.routes.valid(0, 0.002).next_hop == 1
    # after PATH_DISCOVERY_TIME (5.6 s) the same id is new again
    later = rx(r, 5.7, rreq, sender=2, ttl=5)
    assert len(sent(later, Rreq)) == 1


def test_rreq_with_ttl_one_is_not_forwarded() -> None:
    r = AodvRouter(3)
    out = rx(r, 0.0, Rreq(1, 9, 0, 0, 1, unknown_seq=True), sender=0, ttl=1)
    assert sent(out) == []
    assert r.routes.valid(0, 0.0).hop_count == 1  # but the reverse route exists


def test_reverse_route_lifetime_and_sequence_number() -> None:
    r = AodvRouter(3)
    rx(r, 1.0, Rreq(1, 9, 0, orig=0, orig_seq=42, hop_count=2, unknown_seq=True), sender=1, ttl=9)
    e = r.routes.valid(0, 1.0)
    assert (e.next_hop, e.hop_count, e.dest_seq, e.valid_seq) == (1, 3, 42, True)
    # §6.5 MinimalLifetime = now + 2 NET_TRAVERSAL_TIME - 2 HopCount NODE_TRAVERSAL_TIME
    assert e.lifetime_s == pytest.approx(1.0 + 2 * 2.8 - 2 * 3 * 0.04)
    # route to the previous hop, without a valid sequence number
    prev = r.routes.valid(1, 1.0)
    assert prev.hop_count == 1 and not prev.valid_seq


def test_destination_replies_with_max_of_own_and_requested_seq() -> None:
    r = AodvRouter(9)
    r.seq = 3
    out = rx(r, 0.0, Rreq(1, dest=9, dest_seq=5, orig=0, orig_seq=1, hop_count=2), sender=4, ttl=3)
    ((rrep, a),) = sent(out, Rrep)
    assert a.next_hop == 4
    assert (rrep.dest, rrep.orig, rrep.hop_count, rrep.dest_seq) == (9, 0, 0, 5)
    assert rrep.lifetime_ms == 11200  # MY_ROUTE_TIMEOUT = 2 * PATH_DISCOVERY_TIME (§10 MUST)
    assert sent(out, Rreq) == []  # the destination does not re-broadcast


def _intermediate_with_route(seq: int) -> AodvRouter:
    r = AodvRouter(3)
    rx(r, 0.0, Rrep(dest=9, dest_seq=seq, orig=3, lifetime_ms=6000, hop_count=1), sender=5)
    assert r.routes.valid(9, 0.0).hop_count == 2
    return r


@pytest.mark.parametrize(
    ("route_seq", "rreq_seq", "unknown", "dest_only", "answers"),
    [
        (5, 5, False, False, True),  # equal: fresh enough
        (6, 5, False, False, True),  # fresher than asked
        (5, 6, False, False, False),  # older than asked: must forward
        (5, 0, True, False, True),  # originator knows no seq
        (6, 5, False, True, False),  # D flag: only the destination may answer
    ],
)
def test_intermediate_answers_only_from_a_fresh_enough_route(
    route_seq, rreq_seq, unknown, dest_only, answers
) -> None:
    r = _intermediate_with_route(route_seq)
    rreq = Rreq(
        2,
        dest=9,
        dest_seq=rreq_seq,
        orig=0,
        orig_seq=1,
        hop_count=1,
        unknown_seq=unknown,
        destination_only=dest_only,
        gratuitous=False,
    )
    out = rx(r, 0.1, rreq, sender=1, ttl=5)
    rreps = sent(out, Rrep)
    if answers:
        ((rrep, a),) = rreps
        assert a.next_hop == 1 and rrep.dest_seq == route_seq and rrep.hop_count == 2
        assert rrep.lifetime_ms == pytest.approx(5900, abs=1)  # remaining route lifetime
        assert sent(out, Rreq) == []
        assert 1 in r.routes.valid(9, 0.1).precursors  # §6.6.2
        assert 5 in r.routes.valid(0, 0.1).precursors
    else:
        assert rreps == []
        ((fwd, _),) = sent(out, Rreq)
        # forwarded with the max of requested and known destination seq
        assert fwd.dest_seq == max(rreq_seq, route_seq) and not fwd.unknown_seq


def test_gratuitous_rrep_tells_the_destination_about_the_originator() -> None:
    r = _intermediate_with_route(5)
    rreq = Rreq(2, dest=9, dest_seq=5, orig=0, orig_seq=8, hop_count=1, gratuitous=True)
    out = rx(r, 0.1, rreq, sender=1, ttl=5)
    by_hop = {a.next_hop: m for m, a in sent(out, Rrep)}
    grat = by_hop[5]  # towards the destination
    assert (grat.dest, grat.orig, grat.dest_seq, grat.hop_count) == (0, 9, 8, 2)
    assert r.stats["rrep_gratuitous_sent"] == 1


# ----------------------------------------------------------------------------- RREP
def test_rrep_is_forwarded_along_the_reverse_route_with_precursors() -> None:
    r = AodvRouter(3)
    rx(r, 0.0, Rreq(1, 9, 0, orig=0, orig_seq=1, hop_count=1, unknown_seq=True), sender=1, ttl=5)
    out = rx(r, 0.05, Rrep(dest=9, dest_seq=2, orig=0, lifetime_ms=6000, hop_count=1), sender=5)
    ((m, a),) = sent(out, Rrep)
    assert a.next_hop == 1 and m.hop_count == 2
    fwd, rev = r.routes.valid(9, 0.05), r.routes.valid(0, 0.05)
    assert fwd.precursors == {1} and rev.precursors == {5}
    assert rev.lifetime_s >= 0.05 + 3.0  # §6.7: at least ACTIVE_ROUTE_TIMEOUT


def test_older_rrep_does_not_replace_a_fresher_route_but_shorter_one_does() -> None:
    r = AodvRouter(0)
    rx(r, 0.0, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=3), sender=1)
    rx(r, 0.1, Rrep(dest=9, dest_seq=4, orig=0, lifetime_ms=6000, hop_count=0), sender=2)
    assert r.routes.valid(9, 0.1).next_hop == 1  # older seq rejected even though shorter
    rx(r, 0.2, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=1), sender=3)
    assert r.routes.valid(9, 0.2).next_hop == 3  # same seq, fewer hops
    rx(r, 0.3, Rrep(dest=9, dest_seq=6, orig=0, lifetime_ms=6000, hop_count=7), sender=4)
    assert r.routes.valid(9, 0.3).next_hop == 4  # fresher seq, even if longer


def test_rrep_ack_requested_and_missing_ack_blacklists_the_next_hop() -> None:
    r = AodvRouter(9, AodvParams(rrep_ack_required=True))
    out = rx(
        r, 0.0, Rreq(1, dest=9, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True), sender=4, ttl=3
    )
    ((rrep, _),) = sent(out, Rrep)
    assert rrep.ack_required
    (t,) = timers(out, "rrep_ack")
    assert t.at_s == pytest.approx(0.05)  # NEXT_HOP_WAIT
    r.handle(t.at_s, TimerExpired(t.key))
    assert r.blacklist[4] == pytest.approx(0.05 + 16.8)  # BLACKLIST_TIMEOUT
    again = rx(
        r, 1.0, Rreq(2, dest=9, dest_seq=0, orig=0, orig_seq=2, unknown_seq=True), sender=4, ttl=3
    )
    assert again == [] and r.stats["rreq_blacklisted"] == 1
    # after the timeout the neighbour is heard again
    late = rx(
        r, 17.0, Rreq(3, dest=9, dest_seq=0, orig=0, orig_seq=3, unknown_seq=True), sender=4, ttl=3
    )
    assert len(sent(late, Rrep)) == 1


def test_rrep_ack_cancels_the_wait_and_receivers_acknowledge() -> None:
    r = AodvRouter(9, AodvParams(rrep_ack_required=True))
    out = rx(
        r, 0.0, Rreq(1, dest=9, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True), sender=4, ttl=3
    )
    (t,) = timers(out, "rrep_ack")
    assert rx(r, 0.01, RrepAck(), sender=4) == [CancelTimer(t.key)]
    assert r.handle(t.at_s, TimerExpired(t.key)) == [] and 4 not in r.blacklist
    receiver = AodvRouter(4)
    rx(
        receiver,
        0.0,
        Rreq(1, dest=9, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True),
        sender=0,
        ttl=3,
    )
    back = rx(receiver, 0.01, Rrep(9, 1, 0, 6000, ack_required=True), sender=9)
    assert [(type(m), a.next_hop) for m, a in sent(back, RrepAck)] == [(RrepAck, 9)]


def test_failed_rrep_transmission_blacklists_the_neighbour() -> None:
    r = AodvRouter(9)
    out = rx(
        r, 0.0, Rreq(1, dest=9, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True), sender=4, ttl=3
    )
    ((_, a),) = sent(out, Rrep)
    r.handle(0.01, LinkFailure(4, payload=a.payload))
    assert 4 in r.blacklist


# ----------------------------------------------------------------------------- data
def test_data_forwarding_refreshes_lifetimes_and_header() -> None:
    r = AodvRouter(3)
    rx(r, 0.0, Rreq(1, 9, 0, orig=0, orig_seq=1, hop_count=1, unknown_seq=True), sender=1, ttl=5)
    rx(r, 0.05, Rrep(dest=9, dest_seq=2, orig=0, lifetime_ms=1000, hop_count=1), sender=5)
    p = DataPacket(
        uid=0, src=0, dst=9, size_bytes=512, created_s=0.0, ttl=10, hops=1, visited=(0, 1)
    )
    out = r.handle(0.9, DataReceived(p, sender=1))
    ((send,),) = [out]
    assert isinstance(send, SendData) and send.next_hop == 5
    assert (send.packet.ttl, send.packet.visited, send.packet.hops) == (9, (0, 1, 3), 2)
    assert (p.ttl, p.visited, p.hops) == (10, (0, 1), 1)  # the received header is untouched
    for dest in (9, 5, 0, 1):  # destination, next hop, source, previous hop (§6.2)
        assert r.routes.valid(dest, 0.9).lifetime_s >= 0.9 + 3.0


def test_ttl_expiry_and_delivery() -> None:
    r = AodvRouter(3)
    assert r.handle(0.0, DataReceived(pkt(dst=3, ttl=1), sender=1))[0].__class__ is Deliver
    (d,) = r.handle(0.0, DataReceived(pkt(dst=9, ttl=1), sender=1))
    assert isinstance(d, Drop) and d.reason is DropReason.TTL_EXPIRED


def test_data_without_route_at_intermediate_is_dropped_with_rerr_to_sender() -> None:
    r = AodvRouter(3)
    out = r.handle(0.0, DataReceived(pkt(dst=9), sender=1))
    ((rerr, a),) = sent(out, Rerr)
    assert a.next_hop == 1 and rerr.unreachable == ((9, 0),)  # §6.11 case (ii)
    assert [x.reason for x in out if isinstance(x, Drop)] == [DropReason.NO_ROUTE]


# ----------------------------------------------------------------------------- link breaks
def _chain_with_flow():
    net = Net(4, [(0, 1), (1, 2), (2, 3)])
    net.start()
    net.send(1.0, 0, 3)
    net.run(1.5)
    assert len(net.delivered) == 1
    return net


def test_link_break_sends_rerr_to_precursors_and_it_propagates() -> None:
    net = _chain_with_flow()
    r2 = net.routers[2]
    seq_before = r2.routes.valid(3, 1.5).dest_seq
    assert r2.routes.valid(3, 1.5).precursors == {1}
    net.unlink(2, 3)
    net.send(1.6, 0, 3)  # next data packet meets the broken link at node 2
    net.run(1.7)
    rerrs = [(t, n, a.next_hop, m) for t, n, a, m in net.control(kind=Rerr)]
    assert rerrs[0][1:3] == (2, 1)  # unicast to the single precursor
    assert rerrs[0][3].unreachable == ((3, (seq_before + 1) % 2**32),)  # seq incremented
    assert rerrs[1][1:3] == (1, 0)  # node 1 propagates to its precursor
    for node in (0, 1, 2):
        assert net.routers[node].routes.valid(3, 1.7) is None
    assert [d[3] for d in net.dropped] == ["link_break"]


def test_link_break_keeps_the_sequence_number_with_seq_on_break_unchanged() -> None:
    """ns-3 3.44's behaviour (docs/ns3-validation.md): neither the detecting node (§6.11
    rule 1 would increment) nor the nodes upstream (case iii would copy the RERR's number)
    change the broken route's destination sequence number."""
    net = Net(4, [(0, 1), (1, 2), (2, 3)], AodvParams(seq_on_break="unchanged"))
    net.start()
    net.send(1.0, 0, 3)
    net.run(1.5)
    seq_before = {n: net.routers[n].routes.valid(3, 1.5).dest_seq for n in (0, 1, 2)}
    net.unlink(2, 3)
    net.send(1.6, 0, 3)
    net.run(1.7)
    rerrs = [m for _, _, _, m in net.control(kind=Rerr)]
    assert rerrs[0].unreachable == ((3, seq_before[2]),)  # not incremented
    for node in (0, 1, 2):
        assert net.routers[node].routes.valid(3, 1.7) is None
        assert net.routers[node].routes.get(3, 1.7).dest_seq == seq_before[node]


def test_rerr_number_is_not_copied_with_seq_on_break_unchanged() -> None:
    r = AodvRouter(0, AodvParams(seq_on_break="unchanged"))
    rx(r, 0.0, Rrep(dest=8, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    rx(r, 0.1, Rerr(((8, 5),)), sender=1)
    entry = r.routes.get(8, 0.1)
    assert r.routes.valid(8, 0.1) is None and entry.dest_seq == 1


@pytest.mark.parametrize(("mode", "forwarded"), [("rfc", False), ("every", True)])
def test_rrep_that_updates_nothing_is_forwarded_only_with_rrep_forwarding_every(
    mode, forwarded
) -> None:
    """§6.7: an RREP is forwarded when the forward route "has been created or updated";
    ns-3 3.44 forwards every RREP it has a reverse route for."""
    r = AodvRouter(2, AodvParams(rrep_forwarding=mode))
    rx(r, 0.0, Rreq(1, 9, 0, 0, 1, hop_count=0, unknown_seq=True), sender=1, ttl=5)  # reverse
    first = rx(r, 0.01, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=1), 3)
    ((fwd1, a1),) = sent(first, Rrep)
    assert a1.next_hop == 1 and fwd1.hop_count == 2
    # same sequence number, more hops, another neighbour: the route stays via 3
    second = rx(r, 0.02, Rrep(dest=9, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=3), 4)
    assert r.routes.valid(9, 0.02).next_hop == 3 and r.routes.valid(9, 0.02).hop_count == 2
    out = sent(second, Rrep)
    assert bool(out) is forwarded
    if forwarded:
        ((fwd2, a2),) = out
        assert a2.next_hop == 1 and fwd2.hop_count == 4


def test_two_missed_hello_intervals_expire_a_neighbour() -> None:
    r = AodvRouter(0)
    out = rx(r, 0.0, make_hello(7, seq=3, lifetime_ms=2000), sender=7)
    (t,) = timers(out, "neighbour")
    assert t.at_s == pytest.approx(2.0)  # ALLOWED_HELLO_LOSS * HELLO_INTERVAL
    assert r.routes.valid(7, 0.0).dest_seq == 3 and 7 in r.current_neighbours(1.0)
    rx(r, 1.0, make_hello(7, seq=3, lifetime_ms=2000), sender=7)  # heard at 1 s
    # SetTimer.due's promise: due() says where the timer re-arms while the neighbour is
    # heard, before the router is asked
    assert t.due is not None and t.due() == pytest.approx(3.0)
    again = r.handle(2.0, TimerExpired(t.key))
    assert again == [SetTimer(t.key, 3.0)] and 7 in r.current_neighbours(2.0)
    assert again[0].due is not None and again[0].due() == 3.0
    # Hellos due at 2 s and 3 s are missed: lost at 3 s
    r.handle(3.0, TimerExpired(t.key))
    assert 7 not in r.current_neighbours(3.0) and r.stats["neighbours_lost"] == 1
    assert t.due() is None  # forgotten: no work left for the timer
    assert r.routes.valid(7, 3.0) is None


def test_hello_loss_on_a_route_sends_rerr() -> None:
    net = Net(4, [(0, 1), (1, 2), (2, 3)], AodvParams(hello_mode="all"))
    net.start()
    net.send(1.0, 0, 3)
    net.run(1.5)
    net.unlink(2, 3)  # silently: only missing Hellos reveal it
    net.run(5.0)
    rerr = [(n, a.next_hop, m.unreachable[0][0]) for _, n, a, m in net.control(kind=Rerr)]
    assert (2, 1, 3) in rerr
    assert net.routers[0].routes.valid(3, 5.0) is None


@pytest.mark.parametrize(("mode", "idle_node_sends"), [("all", True), ("active-routes", False)])
def test_hello_modes(mode, idle_node_sends) -> None:
    net = Net(5, [(0, 1), (1, 2), (3, 4)], AodvParams(hello_mode=mode))
    net.start()
    for k in range(8):
        net.send(1.0 + 0.5 * k, 0, 2)
    net.run(5.0)
    hellos = {n for _, n, _, m in net.control(kind=Rrep) if m.dest == n and m.orig == n}
    assert {0, 1, 2} <= hellos  # on the active route: Hellos in both modes
    assert (3 in hellos) is idle_node_sends and (4 in hellos) is idle_node_sends


def test_hello_suppressed_by_recent_broadcast() -> None:
    r = AodvRouter(0, AodvParams(hello_mode="all"))
    r.handle(0.5, AppSend(pkt()))  # broadcasts an RREQ at 0.5 s
    assert sent(r.handle(1.0, TimerExpired(("hello",))), Rrep) == []
    assert len(sent(r.handle(2.0, TimerExpired(("hello",))), Rrep)) == 1
    r2 = AodvRouter(0, AodvParams(hello_mode="all", hello_suppressed_by_broadcast=False))
    r2.handle(0.5, AppSend(pkt()))
    assert len(sent(r2.handle(1.0, TimerExpired(("hello",))), Rrep)) == 1


def test_rerr_rate_limit() -> None:
    r = AodvRouter(3)
    n_rerr = 0
    for k in range(15):
        n_rerr += len(sent(r.handle(0.01 * k, DataReceived(pkt(uid=k, dst=9), sender=1)), Rerr))
    assert n_rerr == 10 and r.stats["rerr_rate_limited"] == 5


def test_rerr_only_invalidates_routes_through_its_sender() -> None:
    r = AodvRouter(0)
    rx(r, 0.0, Rrep(dest=8, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=2)
    rx(r, 0.1, Rerr(((8, 2), (9, 2))), sender=1)
    assert r.routes.valid(8, 0.1) is None and r.routes.get(8, 0.1).dest_seq == 2
    assert r.routes.valid(9, 0.1).next_hop == 2


def test_link_failure_at_source_rebuffers_and_rediscovers() -> None:
    r = AodvRouter(0)
    rx(r, 0.0, Rrep(dest=9, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=1), sender=1)
    p = pkt(uid=4)
    (send,) = r.handle(0.1, AppSend(p))
    assert send == SendData(DataPacket(4, 0, 9, 512, 0.0, visited=(0,)), 1)
    out = r.handle(0.11, LinkFailure(1, packet=send.packet))
    assert r.buffered(9) == 1 and len(sent(out, Rreq)) == 1
    # a new route: the packet leaves with the header of the failed send, not visited twice
    again = rx(r, 0.2, Rrep(dest=9, dest_seq=2, orig=0, lifetime_ms=6000, hop_count=1), sender=2)
    assert [a for a in again if isinstance(a, SendData)] == [SendData(send.packet, 2)]


def test_malformed_control_is_counted_not_raised() -> None:
    r = AodvRouter(0)
    assert r.handle(0.0, ControlReceived(b"\x01\x00", 1, 1)) == []
    assert r.stats["control_malformed"] == 1


def test_without_a_buffer_packets_are_dropped_but_discovery_still_runs() -> None:
    r = AodvRouter(0, AodvParams(buffer_packets=0))
    out = r.handle(0.0, AppSend(pkt(uid=1)))
    assert [d.reason for d in out if isinstance(d, Drop)] == [DropReason.BUFFER_OVERFLOW]
    assert len(sent(out, Rreq)) == 1 and 9 in r.discoveries


def test_app_send_uses_a_route_that_appeared_during_a_discovery() -> None:
    r = AodvRouter(0)
    r.handle(0.0, AppSend(pkt(uid=1)))
    # node 9 itself sends us an RREQ: a valid reverse route to 9 now exists
    rx(r, 0.1, Rreq(5, dest=4, dest_seq=0, orig=9, orig_seq=2, unknown_seq=True), sender=9, ttl=1)
    assert 9 not in r.discoveries  # the reverse route ended our discovery ...
    out = r.handle(0.2, AppSend(pkt(uid=2)))
    assert [a.packet.uid for a in out if isinstance(a, SendData)] == [2]  # ... and is used
