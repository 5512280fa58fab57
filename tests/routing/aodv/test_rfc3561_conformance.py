"""RFC 3561 §6.1-§6.13, rule by rule, on one sans-IO AodvRouter (events in, actions out).

Each test's docstring names the section and quotes the rule it checks. Rules the router
does not follow are listed, with the reason, in docs/aodv.md ("MUSTs and SHOULDs not
followed"). Expected values are computed here from the RFC's numbers (§10 defaults in ms),
not read back from the code under test.
"""

from __future__ import annotations

import struct

import pytest
from rfc_helpers import data_sent, fwd_pkt, pkt, relay_with_route, rerr, rx, sent, timers

from ugvnet.config_io import build_model
from ugvnet.errors import InputError
from ugvnet.routing.aodv.messages import (
    Extension,
    Rerr,
    Rrep,
    RrepAck,
    Rreq,
    decode,
    encode,
    make_hello,
    node_to_ipv4_int,
)
from ugvnet.routing.aodv.params import AodvParams
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.base import (
    BROADCAST,
    AppSend,
    ControlReceived,
    DataReceived,
    Drop,
    DropReason,
    LinkFailure,
    SendData,
    TimerExpired,
)

NTT_MS = 40  # NODE_TRAVERSAL_TIME
NET_TRAVERSAL_MS = 2 * NTT_MS * 35  # 2800
PATH_DISCOVERY_MS = 2 * NET_TRAVERSAL_MS  # 5600
DELETE_PERIOD_MS = 5 * max(3000, 1000)  # K * max(ACTIVE_ROUTE_TIMEOUT, HELLO_INTERVAL)


def ring_ms(ttl: int) -> float:
    """RING_TRAVERSAL_TIME = 2 * NODE_TRAVERSAL_TIME * (TTL_VALUE + TIMEOUT_BUFFER)."""
    return 2 * NTT_MS * (ttl + 2)


def discovery_schedule(r: AodvRouter, actions: list, now: float) -> list[tuple[int, float, Rreq]]:
    """Fire the discovery timer until the discovery ends: (IP TTL, wait ms, RREQ) per RREQ."""
    out = []
    while True:
        rreqs = sent(actions, Rreq)
        if not rreqs:
            return out
        (msg, act), (timer,) = rreqs[0], timers(actions, "discovery")
        out.append((act.ttl, (timer.at_s - now) * 1000, msg))
        now = timer.at_s
        actions = r.handle(now, TimerExpired(timer.key))


def lost_route(k: int, params: AodvParams | None = None) -> AodvRouter:
    """Node 0 whose route to 5 (k hops, via 1, seq 8) was lost by a RERR at t = 0."""
    r = AodvRouter(0, params)
    r.handle(0.0, AppSend(pkt()))
    rx(r, 0.0, Rrep(dest=5, dest_seq=8, orig=0, lifetime_ms=6000, hop_count=k - 1), 1, ttl=k)
    assert r.routes.valid(5, 0.0).hop_count == k
    rx(r, 0.01, rerr((5, 9)), 1)
    assert r.routes.valid(5, 0.01) is None
    return r


# ============================================================================ §6.1
def test_6_1_entries_hold_the_latest_sequence_number() -> None:
    """§6.1: "Every route table entry at every node MUST include the latest information
    available about the sequence number" (from RREQs and RREPs alike)."""
    r, _ = relay_with_route(seq=8)
    rx(r, 1.0, Rrep(dest=5, dest_seq=11, orig=0, lifetime_ms=6000, hop_count=2), 2, ttl=3)
    assert r.routes.valid(5, 1.0).dest_seq == 11
    rx(r, 1.1, Rreq(4, dest=7, dest_seq=0, orig=0, orig_seq=30, unknown_seq=True), 0, ttl=5)
    assert r.routes.valid(0, 1.1).dest_seq == 30


def test_6_1_originator_increments_own_seq_before_each_discovery() -> None:
    """§6.1: "Immediately before a node originates a route discovery, it MUST increment its
    own sequence number." """
    r = AodvRouter(0)
    seq0 = r.seq
    (m, _), *_ = sent(r.handle(0.0, AppSend(pkt())), Rreq)
    assert m.orig_seq == seq0 + 1 and r.seq == seq0 + 1


def test_6_1_destination_takes_max_of_own_and_requested_seq() -> None:
    """§6.1: before a RREP the destination "MUST update its own sequence number to the maximum
    of its current sequence number and the destination sequence number in the RREQ"."""
    r = AodvRouter(5)
    (m, _), *_ = sent(rx(r, 0.0, Rreq(1, dest=5, dest_seq=41, orig=0, orig_seq=3), 0), Rrep)
    assert m.dest_seq == 41 and r.seq == 41
    r2 = AodvRouter(5)
    r2.seq = 50
    (m2, _), *_ = sent(rx(r2, 0.0, Rreq(1, dest=5, dest_seq=41, orig=0, orig_seq=3), 0), Rrep)
    assert m2.dest_seq == 50


def test_6_1_own_seq_rolls_over_as_unsigned() -> None:
    """§6.1: increments "MUST" treat the number as unsigned: 4294967295 + 1 is 0."""
    r = AodvRouter(0)
    r.seq = 0xFFFFFFFF
    (m, _), *_ = sent(r.handle(0.0, AppSend(pkt())), Rreq)
    assert m.orig_seq == 0


def test_6_1_signed_comparison_keeps_a_wrapped_fresher_number() -> None:
    """§6.1: "This comparison MUST be done using signed 32-bit arithmetic": 5 is fresher
    than 4294967290 (their difference is 11 modulo 2^32)."""
    r, _ = relay_with_route(seq=0xFFFFFFFA)
    rx(r, 1.0, Rrep(dest=5, dest_seq=5, orig=0, lifetime_ms=6000, hop_count=4), 3, ttl=3)
    entry = r.routes.valid(5, 1.0)
    assert entry.dest_seq == 5 and entry.next_hop == 3


def test_6_1_stale_information_is_discarded() -> None:
    """§6.1: information whose sequence number is older than the stored one "MUST be
    discarded" (an RREP with an older number, even if shorter; a RERR's older number)."""
    r, _ = relay_with_route(seq=8, hops_beyond=3)
    out = rx(r, 1.0, Rrep(dest=5, dest_seq=7, orig=0, lifetime_ms=6000, hop_count=0), 3, ttl=3)
    entry = r.routes.valid(5, 1.0)
    assert entry.dest_seq == 8 and entry.next_hop == 2 and not sent(out, Rrep)
    rx(r, 1.5, rerr((5, 3)), 2)  # the route through 2 is gone, but 3 is older than 8
    assert r.routes.get(5, 1.5).dest_seq == 8


def test_6_1_invalid_route_updated_by_equally_fresh_information() -> None:
    """§6.1: fresh enough information ("at least equal to the recorded sequence number") for
    a route marked invalid "the node SHOULD update its route table information"."""
    r, _ = relay_with_route(seq=8)
    rx(r, 1.0, rerr((5, 9)), 2)
    assert r.routes.valid(5, 1.0) is None
    rx(r, 1.1, Rrep(dest=5, dest_seq=9, orig=0, lifetime_ms=6000, hop_count=3), 3, ttl=3)
    entry = r.routes.valid(5, 1.1)
    assert entry is not None and entry.next_hop == 3 and entry.hop_count == 4


# ============================================================================ §6.3
def test_6_3_unknown_sequence_number_sets_u() -> None:
    """§6.3: "If no sequence number is known, the unknown sequence number flag MUST be set." """
    (m, _), *_ = sent(AodvRouter(0).handle(0.0, AppSend(pkt())), Rreq)
    assert m.unknown_seq and m.dest_seq == 0


def test_6_3_gratuitous_flag_set_by_default() -> None:
    """§6.3: generation of an RREP by an intermediate node "SHOULD be accompanied by some
    action that notifies the destination": the originator sets G."""
    (m, _), *_ = sent(AodvRouter(0).handle(0.0, AppSend(pkt())), Rreq)
    assert m.gratuitous


def test_6_3_rreq_ratelimit() -> None:
    """§6.3: "A node SHOULD NOT originate more than RREQ_RATELIMIT RREQ messages per second." """
    r = AodvRouter(0)
    count = 0
    for k in range(15):
        count += len(sent(r.handle(0.01 * k, AppSend(pkt(uid=k, dst=10 + k))), Rreq))
    assert count == 10


def test_6_3_each_attempt_has_a_new_rreq_id_and_backoff_doubles() -> None:
    """§6.3: "Each new attempt MUST increment and update the RREQ ID" and repeated attempts
    "MUST utilize a binary exponential backoff" (2800, 5600, 11200 ms at NET_DIAMETER)."""
    r = AodvRouter(0, AodvParams(ttl_start=35, ttl_increment=35, ttl_threshold=35))
    sched = discovery_schedule(r, r.handle(0.0, AppSend(pkt())), 0.0)
    ids = [m.rreq_id for _, _, m in sched]
    assert ids == sorted(set(ids)) and len(ids) == 3
    assert [w for _, w, _ in sched] == pytest.approx(
        [NET_TRAVERSAL_MS, 2 * NET_TRAVERSAL_MS, 4 * NET_TRAVERSAL_MS]
    )


def test_6_3_data_buffered_fifo_then_dropped_when_discovery_fails() -> None:
    """§6.3: waiting data "SHOULD be buffered", "SHOULD be first-in, first-out", and after
    the last retry "SHOULD be dropped from the buffer" (the driver reports the drops)."""
    r = AodvRouter(0)
    actions = r.handle(0.0, AppSend(pkt(uid=1)))
    actions += r.handle(0.001, AppSend(pkt(uid=2)))
    assert r.buffered(5) == 2
    out = rx(r, 0.1, Rrep(dest=5, dest_seq=1, orig=0, lifetime_ms=6000, hop_count=0), 5)
    assert [a.packet.uid for a in out if isinstance(a, SendData)] == [1, 2]
    r2 = AodvRouter(0)
    actions = r2.handle(0.0, AppSend(pkt(uid=3)))
    now, drops = 0.0, []
    while timers(actions, "discovery"):
        (timer,) = timers(actions, "discovery")
        now = timer.at_s
        actions = r2.handle(now, TimerExpired(timer.key))
        drops += [a for a in actions if isinstance(a, Drop)]
    assert now < 30.0  # the buffer timeout (30 s) did not expire first
    assert [(d.packet.uid, d.reason) for d in drops] == [(3, DropReason.NO_ROUTE)]


# ============================================================================ §6.4
@pytest.mark.parametrize(
    ("k", "ttls"),
    [(4, [6, 35, 35, 35]), (2, [4, 6, 35, 35, 35]), (5, [7, 35, 35, 35])],
)
def test_6_4_ring_after_a_lost_route_of_k_hops(k: int, ttls: list[int]) -> None:
    """§6.4: after route loss "the TTL in the RREQ IP header is initially set to the Hop
    Count plus TTL_INCREMENT", incremented "until TTL = TTL_THRESHOLD is reached. Beyond
    this TTL = NET_DIAMETER is used", with RING_TRAVERSAL_TIME then NET_TRAVERSAL_TIME."""
    r = lost_route(k)
    sched = discovery_schedule(r, r.handle(1.0, AppSend(pkt(uid=2))), 1.0)
    assert [t for t, _, _ in sched] == ttls
    rings = [t for t in ttls if t != 35]
    expected = [ring_ms(t) for t in rings] + [NET_TRAVERSAL_MS * 2**j for j in range(3)]
    assert [w for _, w, _ in sched] == pytest.approx(expected)


@pytest.mark.parametrize(
    ("mode", "ttls"),
    [
        ("off", [1, 3, 5, 7, 35, 35, 35]),
        ("active-routes", [1, 3, 5, 7, 35, 35, 35]),
        ("all", [2, 4, 6, 35, 35, 35]),
    ],
)
def test_6_4_fresh_ring_uses_ttl_start_and_threshold(mode: str, ttls: list[int]) -> None:
    """§6.4: "the originating node SHOULD use an expanding ring search", TTL_START then
    + TTL_INCREMENT up to TTL_THRESHOLD; §10: "TTL_START should be set to at least 2 if
    Hello messages are used" (applied when every node sends Hellos, docs/aodv.md)."""
    r = AodvRouter(0, AodvParams(hello_mode=mode))
    sched = discovery_schedule(r, r.handle(0.0, AppSend(pkt())), 0.0)
    assert [t for t, _, _ in sched] == ttls
    rings = [t for t in ttls if t != 35]
    expected = [ring_ms(t) for t in rings] + [NET_TRAVERSAL_MS * 2**j for j in range(3)]
    assert [w for _, w, _ in sched] == pytest.approx(expected)


def test_6_4_invalid_entry_kept_for_delete_period() -> None:
    """§6.4: "An expired routing table entry SHOULD NOT be expunged before (current_time +
    DELETE_PERIOD)"."""
    r = lost_route(4)
    assert r.routes.get(5, 0.01 + DELETE_PERIOD_MS / 1000 - 0.001) is not None
    assert r.routes.get(5, 0.01 + DELETE_PERIOD_MS / 1000 + 0.001) is None


def test_6_4_entry_waiting_for_rrep_keeps_its_sequence_number() -> None:
    """§6.4: "Any routing table entry waiting for a RREP SHOULD NOT be expunged before
    (current_time + 2 * NET_TRAVERSAL_TIME)": every RREQ of a discovery started shortly
    before the DELETE_PERIOD ends still carries the known number 9 with U = 0."""
    r = lost_route(4)
    sched = discovery_schedule(r, r.handle(14.0, AppSend(pkt(uid=2))), 14.0)
    assert len(sched) == 4
    assert all(m.dest_seq == 9 and not m.unknown_seq for _, _, m in sched)


# ============================================================================ §6.5
def test_6_5_reverse_route_lifetime_refreshed_whenever_an_rreq_arrives() -> None:
    """§6.5: "Whenever a RREQ message is received, the Lifetime of the reverse route entry
    ... is set to be the maximum of (ExistingLifetime, MinimalLifetime)", MinimalLifetime =
    now + 2*NET_TRAVERSAL_TIME - 2*HopCount*NODE_TRAVERSAL_TIME."""
    r = AodvRouter(1)
    req = Rreq(1, dest=9, dest_seq=0, orig=3, orig_seq=5, hop_count=1, unknown_seq=True)
    rx(r, 0.0, req, 0, ttl=5)
    minimal_ms = 2 * NET_TRAVERSAL_MS - 2 * 2 * NTT_MS
    assert r.routes.valid(3, 0.0).lifetime_s * 1000 == pytest.approx(minimal_ms)
    rx(r, 3.0, Rreq(2, dest=9, dest_seq=0, orig=3, orig_seq=5, hop_count=1), 0, ttl=5)
    assert r.routes.valid(3, 3.0).lifetime_s * 1000 == pytest.approx(3000 + minimal_ms)


def test_6_5_forwarder_does_not_modify_its_own_destination_seq() -> None:
    """§6.5: the forwarded RREQ carries max(received, known) destination sequence number, but
    "the forwarding node MUST NOT modify its maintained value"."""
    r, _ = relay_with_route(seq=8, params=AodvParams(destination_only=True))
    out = rx(r, 1.0, Rreq(7, dest=5, dest_seq=20, orig=3, orig_seq=1, destination_only=True), 0, 4)
    (m, act), *_ = sent(out, Rreq)
    assert m.dest_seq == 20 and act.ttl == 3
    assert r.routes.get(5, 1.0).dest_seq == 8


def test_6_5_intermediate_reply_with_g_sends_gratuitous_rrep() -> None:
    """§6.5 and §6.6.3: "If, in response to a RREQ with the 'G' flag set, an intermediate node
    returns a RREP, it MUST also unicast a gratuitous RREP to the destination node"."""
    r, _ = relay_with_route(seq=8)
    out = rx(r, 1.0, Rreq(9, dest=5, dest_seq=8, orig=3, orig_seq=4, gratuitous=True), 4, ttl=5)
    by_hop = {act.next_hop: m for m, act in sent(out, Rrep)}
    assert set(by_hop) == {4, 2}
    grat = by_hop[2]
    assert (grat.dest, grat.dest_seq, grat.orig, grat.hop_count) == (3, 4, 5, 1)


def test_6_6_intermediate_does_not_answer_through_the_rreq_sender() -> None:
    """§6.6 (ns-3 and INET): an intermediate node does not answer from a route whose next hop
    is the RREQ's sender; that reply would point the sender back at itself (a 2-node loop)."""
    r, _ = relay_with_route(seq=8)  # route to 5 via 2
    out = rx(r, 1.0, Rreq(9, dest=5, dest_seq=8, orig=3, orig_seq=4), 2, ttl=5)
    assert not sent(out, Rrep)
    assert [act.next_hop for _, act in sent(out, Rreq)] == [BROADCAST]


# ============================================================================ §6.6
def test_6_6_1_destination_rrep_fields() -> None:
    """§6.6.1: the destination "MUST increment its own sequence number by one if the sequence
    number in the RREQ packet is equal to that incremented value", hop count 0, lifetime
    MY_ROUTE_TIMEOUT."""
    r = AodvRouter(5)
    r.seq = 6
    (m, act), *_ = sent(rx(r, 0.0, Rreq(1, dest=5, dest_seq=7, orig=0, orig_seq=3), 0), Rrep)
    assert (m.dest_seq, m.hop_count, m.orig) == (7, 0, 0)
    assert m.lifetime_ms == round(AodvParams().my_route_timeout_s * 1000)
    assert act.next_hop == 0


def test_6_6_2_intermediate_rrep_fields_and_precursors() -> None:
    """§6.6.2: the intermediate node copies its sequence number, its hop count and the
    remaining lifetime, and puts the RREQ's last hop into the forward route's precursors and
    the next hop towards the destination into the reverse route's."""
    r, _ = relay_with_route(seq=8, hops_beyond=2)
    out = rx(r, 2.0, Rreq(9, dest=5, dest_seq=8, orig=3, orig_seq=4), 4, ttl=5)
    (m, act), *_ = sent(out, Rrep)
    assert (m.dest, m.dest_seq, m.hop_count, m.orig, act.next_hop) == (5, 8, 3, 3, 4)
    assert m.lifetime_ms == 6000 - 2000
    assert 4 in r.routes.valid(5, 2.0).precursors and 2 in r.routes.valid(3, 2.0).precursors


def test_6_6_d_flag_only_destination_answers() -> None:
    """§6.6 (ii): an intermediate node answers only if "the 'destination only' ('D') flag is
    NOT set"."""
    r, _ = relay_with_route(seq=8)
    out = rx(r, 1.0, Rreq(9, dest=5, dest_seq=8, orig=3, orig_seq=4, destination_only=True), 4, 5)
    assert not sent(out, Rrep) and sent(out, Rreq)


def test_6_6_rrep_ip_ttl_reaches_the_originator() -> None:
    """§6.6 "the RREP is unicast to the next hop toward the originator": its IP TTL is the
    hop count to the originator, so implementations that decrement it (ns-3 drops a RREP
    it must forward with TTL < 2) pass it on; a Hello keeps TTL 1 (§6.9)."""
    r = AodvRouter(5)
    req = Rreq(1, dest=5, dest_seq=0, orig=0, orig_seq=3, hop_count=2, unknown_seq=True)
    (m, act), *_ = sent(rx(r, 0.0, req, 4, ttl=33), Rrep)
    assert act.next_hop == 4 and act.ttl == 3
    _, actions = relay_with_route(hops_beyond=2)
    (fwd, fact), *_ = sent(actions, Rrep)
    assert fact.next_hop == 0 and fact.ttl >= 1 and fwd.hop_count == 3


# ============================================================================ §6.7
def test_6_7_rrep_confirming_an_existing_route_is_forwarded() -> None:
    """§6.7: the RREP goes on towards the originator; a route that already equals what the
    RREP offers (a Hello route: same next hop, number and hop count) is refreshed and the
    RREP forwarded, or discoveries with the D flag never complete (issue 13, item 1)."""
    r = AodvRouter(1, AodvParams(hello_mode="all"))
    rx(r, 0.0, make_hello(2, seq=5, lifetime_ms=2000), 2)
    rx(r, 0.1, Rreq(1, dest=2, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True), 0, ttl=5)
    out = rx(r, 0.2, Rrep(dest=2, dest_seq=5, orig=0, lifetime_ms=11200, hop_count=0), 2, ttl=2)
    ((m, act),) = sent(out, Rrep)
    assert act.next_hop == 0 and m.hop_count == 1 and m.dest == 2
    assert r.routes.valid(2, 0.2).lifetime_s == pytest.approx(0.2 + 11.2)
    assert 0 in r.routes.valid(2, 0.2).precursors


def test_6_7_rrep_not_updating_the_route_is_not_forwarded() -> None:
    """§6.7: the RREP is forwarded only "if ... a forward route has been created or updated"
    (a same-number RREP over a longer path changes nothing and stops here)."""
    r, _ = relay_with_route(seq=8, hops_beyond=1)
    out = rx(r, 1.0, Rrep(dest=5, dest_seq=8, orig=0, lifetime_ms=6000, hop_count=4), 3, ttl=3)
    assert not sent(out, Rrep) and r.routes.valid(5, 1.0).next_hop == 2


def test_6_7_route_fields_after_rrep_and_reverse_route_lifetime() -> None:
    """§6.7: the forward route is "marked as active", sequence number valid, next hop the
    sender, hop count New Hop Count, expiry now + Lifetime; the reverse route's lifetime is
    max(existing, now + ACTIVE_ROUTE_TIMEOUT)."""
    r, actions = relay_with_route(seq=8, hops_beyond=2)
    e = r.routes.valid(5, 0.0)
    assert (e.dest_seq, e.valid_seq, e.next_hop, e.hop_count) == (8, True, 2, 3)
    assert e.lifetime_s == pytest.approx(6.0)
    assert r.routes.valid(0, 0.0).lifetime_s >= 3.0
    assert 2 in r.routes.valid(0, 0.0).precursors and 0 in e.precursors


# ============================================================================ §5.4 / §6.8
def test_6_8_rrep_with_a_flag_is_acknowledged() -> None:
    """§5.4: "The Route Reply Acknowledgment (RREP-ACK) message MUST be sent in response to a
    RREP message with the 'A' bit set"."""
    r = AodvRouter(0)
    r.handle(0.0, AppSend(pkt()))
    out = rx(r, 0.1, Rrep(dest=5, dest_seq=1, orig=0, lifetime_ms=6000, ack_required=True), 5)
    assert [act.next_hop for _, act in sent(out, RrepAck)] == [5]


def test_6_8_blacklisted_neighbour_rreqs_ignored() -> None:
    """§6.8: "A node ignores all RREQs received from any node in its blacklist set." """
    r, _ = relay_with_route()
    rrep = Rrep(dest=5, dest_seq=8, orig=0, lifetime_ms=6000)
    r.handle(0.5, LinkFailure(0, payload=encode(rrep)))
    out = rx(r, 0.6, Rreq(2, dest=7, dest_seq=0, orig=0, orig_seq=9, unknown_seq=True), 0, 5)
    assert out == [] and r.stats["rreq_blacklisted"] == 1


# ============================================================================ §6.9
def test_6_9_hellos_only_on_active_routes_by_default() -> None:
    """§6.9: "A node SHOULD only use hello messages if it is part of an active route." """
    r = AodvRouter(1)
    assert not sent(r.handle(0.0, TimerExpired(("hello",))), Rrep)
    r2, _ = relay_with_route()
    assert sent(r2.handle(1.5, TimerExpired(("hello",))), Rrep)


def test_6_9_hello_loss_means_link_lost_and_6_11_follows() -> None:
    """§6.9: no packet from a neighbour for ALLOWED_HELLO_LOSS * HELLO_INTERVAL: "the node
    SHOULD assume that the link to this neighbor is currently lost" and "SHOULD proceed as in
    Section 6.11" (RERR to the precursors)."""
    r, _ = relay_with_route()
    rx(r, 0.0, make_hello(2, seq=8, lifetime_ms=2000), 2)
    out = r.handle(2.0 + 1e-9, TimerExpired(("neighbour", 2)))
    ((m, act),) = sent(out, Rerr)
    assert 5 in dict(m.unreachable) and act.next_hop == 0


def test_6_9_hello_creates_active_route_with_the_hello_seq() -> None:
    """§6.9: the node "SHOULD make sure that it has an active route to the neighbor", and the
    route "MUST subsequently contain the latest Destination Sequence Number from the Hello
    message" (also when the stored number is higher)."""
    r = AodvRouter(1)
    rx(r, 0.0, Rreq(1, dest=9, dest_seq=0, orig=2, orig_seq=10, unknown_seq=True), 2, ttl=1)
    assert r.routes.valid(2, 0.0).dest_seq == 10
    rx(r, 0.5, make_hello(2, seq=7, lifetime_ms=2000), 2)
    e = r.routes.valid(2, 0.5)
    assert (e.dest_seq, e.valid_seq, e.hop_count, e.next_hop) == (7, True, 1, 2)
    assert e.lifetime_s >= 0.5 + 2.0
    r2, _ = relay_with_route()  # a multi-hop route to a node that then says Hello
    rx(r2, 1.0, make_hello(5, seq=3, lifetime_ms=2000), 5)
    e2 = r2.routes.valid(5, 1.0)
    assert (e2.next_hop, e2.hop_count, e2.dest_seq) == (5, 1, 3)


def test_6_9_hello_with_unspecified_originator_is_a_hello() -> None:
    """§6.9 leaves the Hello's originator open; INET sends 0.0.0.0: such an RREP (hop count
    0, destination = sender) is a Hello and the neighbour is learned."""
    body = struct.pack(">BBBBIIII", 2, 0, 0, 0, node_to_ipv4_int(4), 12, 0, 2000)
    r = AodvRouter(1)
    r.handle(0.0, ControlReceived(body, 4, 1))
    assert 4 in r.current_neighbours(0.0) and r.routes.valid(4, 0.0).dest_seq == 12
    assert r.stats["control_malformed"] == 0 and r.stats["hello_received"] == 1


# ============================================================================ §6.10
def test_6_10_link_layer_feedback_is_corrective_action() -> None:
    """§6.10: "the forwarding node SHOULD assume that the link is lost, and take corrective
    action by following the methods specified in Section 6.11" (link-layer feedback)."""
    r, _ = relay_with_route()
    p = fwd_pkt(uid=4)
    (p,) = data_sent(r.handle(0.5, DataReceived(p, 0)))  # the header 1 sent
    out = r.handle(0.6, LinkFailure(2, packet=p))
    ((m, _),) = sent(out, Rerr)
    assert dict(m.unreachable)[5] == 9  # incremented (§6.11 rule 1)
    assert r.routes.valid(5, 0.6) is None


# ============================================================================ §6.11
def test_6_11_rerr_ratelimit() -> None:
    """§6.11: "a node SHOULD NOT generate more than RERR_RATELIMIT RERR messages per second." """
    r = AodvRouter(1)
    count = sum(
        len(sent(r.handle(0.01 * k, DataReceived(fwd_pkt(uid=k, dst=50 + k), 0)), Rerr))
        for k in range(15)
    )
    assert count == 10


def test_6_11_single_precursor_gets_a_unicast() -> None:
    """§6.11: "In case there is only one unique neighbor that needs to receive the RERR, the
    RERR SHOULD be unicast toward that neighbor." """
    r, _ = relay_with_route()
    out = rx(r, 1.0, rerr((5, 9)), 2)
    ((m, act),) = sent(out, Rerr)
    assert act.next_hop == 0 and act.ttl == 1


def test_6_11_case_ii_increments_seq_and_resets_lifetime() -> None:
    """§6.11 rules 1 and 3: the sequence number "is incremented for cases (i) and (ii)", and
    "If a data packet is received for an invalid route, the Lifetime field is updated to
    current time plus DELETE_PERIOD"."""
    r, _ = relay_with_route(seq=8)
    rx(r, 1.0, rerr((5, 9)), 2)  # invalid, seq 9, deleted at 16 s
    out = r.handle(10.0, DataReceived(fwd_pkt(uid=1), 0))
    ((m, act),) = sent(out, Rerr)
    assert m.unreachable == ((5, 10),) and act.next_hop == 0
    assert r.routes.get(5, 10.0 + DELETE_PERIOD_MS / 1000 - 0.01) is not None


def test_6_11_case_iii_copies_seq_and_keeps_entry_delete_period() -> None:
    """§6.11 (iii): the sequence number is "copied from the incoming RERR", the entry is
    invalidated and "Before this time [now + DELETE_PERIOD], the entry SHOULD NOT be
    deleted"; only routes whose next hop sent the RERR are affected."""
    r, _ = relay_with_route(seq=8)
    rx(r, 1.0, rerr((5, 12), (0, 40)), 2)  # 0 is reached via 0, not via 2
    e = r.routes.get(5, 1.0)
    assert not e.is_valid(1.0) and e.dest_seq == 12
    assert r.routes.get(5, 1.0 + DELETE_PERIOD_MS / 1000 - 0.01) is not None
    assert r.routes.valid(0, 1.0) is not None


def test_6_11_precursors_kept_when_rerr_is_rate_limited() -> None:
    """§6.11: precursors "will receive notifications ... in the event of ... loss of the
    next hop link": a RERR suppressed by RERR_RATELIMIT does not forget them."""
    r, _ = relay_with_route(params=AodvParams(rerr_ratelimit=1))
    r.handle(
        0.5, DataReceived(fwd_pkt(uid=9, src=3, dst=77), 3)
    )  # spends the one RERR of this second
    out = rx(r, 0.6, rerr((5, 9)), 2)
    assert not sent(out, Rerr) and r.stats["rerr_rate_limited"] == 1
    assert r.routes.get(5, 0.6).precursors == {0}


def test_6_11_lost_neighbour_leaves_every_precursor_list() -> None:
    """§6.2/§6.11: precursors are neighbours; a neighbour found lost is taken out of every
    precursor list, so a later RERR goes only to neighbours still there."""
    r, _ = relay_with_route()
    rx(r, 0.1, Rreq(2, dest=5, dest_seq=8, orig=3, orig_seq=1), 3, ttl=5)  # 3 becomes one
    assert r.routes.valid(5, 0.1).precursors == {0, 3}
    r.handle(0.2, LinkFailure(3, payload=encode(rerr((77, 1)))))
    out = rx(r, 0.3, rerr((5, 9)), 2)
    assert [act.next_hop for _, act in sent(out, Rerr)] == [0]


# ============================================================================ §6.12
def repair_params(**kw: object) -> AodvParams:
    return AodvParams(local_repair=True, **kw)


def repairing_relay(hops_beyond: int = 2) -> tuple[AodvRouter, list]:
    r, _ = relay_with_route(params=repair_params(), hops_beyond=hops_beyond)
    p = fwd_pkt(uid=4)
    (p,) = data_sent(r.handle(0.5, DataReceived(p, 0)))  # the header 1 sent
    return r, r.handle(0.6, LinkFailure(2, packet=p))


def test_6_12_local_repair_rreq_ttl_and_seq() -> None:
    """§6.12: "the node increments the sequence number for the destination and then
    broadcasts a RREQ", TTL "max(MIN_REPAIR_TTL, 0.5 * #hops) + LOCAL_ADD_TTL", MIN_REPAIR_TTL
    the last known hop count; "During local repair data packets SHOULD be buffered"."""
    r, out = repairing_relay(hops_beyond=2)  # 3 hops to 5, 1 hop back to 0
    ((m, act),) = sent(out, Rreq)
    assert (m.dest, m.dest_seq, m.unknown_seq, act.ttl) == (5, 9, False, max(3, 0.5) + 2)
    # the RERR of the break lists the lost neighbour 2, not the destination under repair
    assert all(5 not in dict(m.unreachable) for m, _ in sent(out, Rerr)) and r.buffered(5) == 1
    more = r.handle(0.61, DataReceived(fwd_pkt(uid=5), 0))
    assert r.buffered(5) == 2 and not sent(more, Rerr)


def test_6_12_repair_fails_then_rerr_and_drop() -> None:
    """§6.12: without a RREP by the end of the discovery period "it proceeds as described in
    Section 6.11 by transmitting a RERR message for that destination"."""
    r, out = repairing_relay()
    (timer,) = timers(out, "discovery")
    fail = r.handle(timer.at_s, TimerExpired(timer.key))
    ((m, act),) = sent(fail, Rerr)
    assert m.unreachable == ((5, 9),) and not m.no_delete and act.next_hop == 0
    assert [(a.packet.uid, a.reason) for a in fail if isinstance(a, Drop)] == [
        (4, DropReason.LINK_BREAK)
    ]


@pytest.mark.parametrize(("new_hops_beyond", "n_rerr"), [(1, 0), (4, 1)])
def test_6_12_longer_repaired_route_sends_rerr_with_n(new_hops_beyond: int, n_rerr: int) -> None:
    """§6.12: "If the hop count of the newly determined route to the destination is greater
    than the hop count of the previously known route the node SHOULD issue a RERR message for
    the destination, with the 'N' bit set"; buffered data goes out on the new route."""
    r, _ = repairing_relay(hops_beyond=2)
    rrep = Rrep(dest=5, dest_seq=9, orig=1, lifetime_ms=6000, hop_count=new_hops_beyond)
    out = rx(r, 0.65, rrep, 3, ttl=1)
    rerrs = sent(out, Rerr)
    assert len(rerrs) == n_rerr
    if rerrs:
        assert rerrs[0][0].no_delete and rerrs[0][1].next_hop == 0
    assert [(a.packet.uid, a.next_hop) for a in out if isinstance(a, SendData)] == [(4, 3)]


def test_6_12_rerr_with_n_flag_does_not_delete_and_is_passed_on() -> None:
    """§6.12: "A node that receives a RERR message with the 'N' flag set MUST NOT delete the
    route to that destination"; it is retransmitted if it came from the next hop and the
    route has precursors."""
    r, _ = relay_with_route()
    out = rx(r, 1.0, rerr((5, 9), no_delete=True), 2)
    assert r.routes.valid(5, 1.0) is not None
    ((m, act),) = sent(out, Rerr)
    assert m.no_delete and act.next_hop == 0


def test_6_12_other_routes_over_the_link_are_invalidated() -> None:
    """§6.12: "Other routes using the same link MUST be marked as invalid" (their RERR goes out
    at once; only the packet's destination is repaired)."""
    r, _ = relay_with_route(params=repair_params())
    rx(r, 0.1, Rreq(3, dest=6, dest_seq=0, orig=0, orig_seq=2, unknown_seq=True), 0, ttl=5)
    rx(r, 0.1, Rrep(dest=6, dest_seq=2, orig=0, lifetime_ms=6000, hop_count=1), 2, ttl=3)
    p = fwd_pkt(uid=4)
    (p,) = data_sent(r.handle(0.5, DataReceived(p, 0)))  # the header 1 sent
    out = r.handle(0.6, LinkFailure(2, packet=p))
    assert r.routes.valid(6, 0.6) is None
    ((m, _),) = sent(out, Rerr)
    assert dict(m.unreachable)[6] == 3 and 5 not in dict(m.unreachable)


def test_6_12_local_repair_off_by_default() -> None:
    """§6.12 "MAY choose to repair": off by default (as ns-3): a break sends the RERR at once."""
    r, _ = relay_with_route()
    p = fwd_pkt(uid=4)
    (p,) = data_sent(r.handle(0.5, DataReceived(p, 0)))  # the header 1 sent
    out = r.handle(0.6, LinkFailure(2, packet=p))
    assert sent(out, Rerr) and not sent(out, Rreq)


# ============================================================================ §6.13
def test_6_13_rebooted_node_stays_silent_for_delete_period() -> None:
    """§6.13: "each node on reboot waits for DELETE_PERIOD before transmitting any route
    discovery messages"; it "SHOULD create route entries" from control packets "but MUST not
    forward any control packets"; its sequence number starts at zero."""
    r = AodvRouter(1)
    r.start(0.0, after_reboot=True)
    assert r.seq == 0
    out = rx(r, 1.0, Rreq(1, dest=9, dest_seq=0, orig=0, orig_seq=4, unknown_seq=True), 0, 5)
    assert not sent(out) and r.routes.valid(0, 1.0) is not None
    out = r.handle(2.0, AppSend(pkt(uid=1, src=1, dst=9)))
    assert not sent(out, Rreq) and r.buffered(9) == 1
    later = r.handle(DELETE_PERIOD_MS / 1000, TimerExpired(("reboot",)))
    assert [m.dest for m, _ in sent(later, Rreq)] == [9]


def test_6_13_data_during_wait_broadcasts_rerr_and_resets_the_timer() -> None:
    """§6.13: a data packet for another destination: the node "SHOULD broadcast a RERR" and
    "MUST reset the waiting timer to expire after current time plus DELETE_PERIOD"."""
    r = AodvRouter(1)
    r.start(0.0, after_reboot=True)
    out = r.handle(5.0, DataReceived(fwd_pkt(uid=1, src=0, dst=9), 0))
    ((m, act),) = sent(out, Rerr)
    assert m.unreachable[0][0] == 9 and act.next_hop == BROADCAST
    (timer,) = timers(out, "reboot")
    assert timer.at_s == pytest.approx(5.0 + DELETE_PERIOD_MS / 1000)
    assert not sent(r.handle(15.0, TimerExpired(("reboot",))), Rreq)  # stale timer: still waiting
    out = r.handle(16.0, AppSend(pkt(uid=2, src=1, dst=9)))
    assert not sent(out, Rreq)


def test_6_13_rreq_for_us_during_wait_sets_own_seq() -> None:
    """§6.13: "Its own sequence number gets updated once it receives a RREQ from any other
    node, as the RREQ always carries the maximum destination sequence number seen"."""
    r = AodvRouter(5)
    r.start(0.0, after_reboot=True)
    out = rx(r, 1.0, Rreq(1, dest=5, dest_seq=33, orig=0, orig_seq=4), 0, 5)
    assert not sent(out) and r.seq == 33


# ============================================================================ §9, §10
def test_9_zero_length_extension_is_accepted() -> None:
    """§9: "Length: The length of the type-specific data" (0 is a length): a zero-length
    extension does not make the message malformed."""
    body = encode(Rreq(1, dest=5, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True)) + b"\x05\x00"
    msg = decode(body)
    assert msg.extensions == (Extension(5, b""),)
    r = AodvRouter(1)
    out = r.handle(0.0, ControlReceived(body, 0, 5))
    assert sent(out, Rreq) and r.stats["control_malformed"] == 0


def test_9_unknown_extension_type_128_or_more_is_not_skipped() -> None:
    """§9: "Extensions with types between 128 and 255 may NOT be skipped": a message with an
    unknown one is discarded; an unknown type below 128 is skipped."""
    req = Rreq(1, dest=5, dest_seq=0, orig=0, orig_seq=1, unknown_seq=True)
    r = AodvRouter(1)
    out = rx(r, 0.0, Rreq(**{**_fields(req), "extensions": (Extension(200, b"x"),)}), 0, 5)
    assert out == [] and r.routes.get(0, 0.0) is None
    assert r.stats["control_unknown_extension"] == 1
    out = rx(
        AodvRouter(1), 0.0, Rreq(**{**_fields(req), "extensions": (Extension(99, b"x"),)}), 0, 5
    )
    assert sent(out, Rreq)


def _fields(msg: Rreq) -> dict:
    return {k: getattr(msg, k) for k in msg.__slots__}


def test_10_my_route_timeout_and_validation() -> None:
    """§10: "The configured value for MY_ROUTE_TIMEOUT MUST be at least 2 *
    PATH_DISCOVERY_TIME" (11.2 s with the defaults); it can be set on its own."""
    assert AodvParams().my_route_timeout_s * 1000 == pytest.approx(2 * PATH_DISCOVERY_MS)
    assert AodvParams(my_route_timeout_s=20.0).my_route_timeout_s == 20.0
    with pytest.raises(InputError, match="my_route_timeout_s"):
        build_model(AodvParams, {"my_route_timeout_s": 6.0}, "protocol.params")
    assert AodvParams(ttl_start=1, hello_mode="all").ttl_start == 1  # a SHOULD: allowed
    assert AodvParams(hello_mode="off").ttl_start == 1
    assert AodvParams().ttl_start == 1  # Hellos only on active routes
    assert AodvParams(hello_mode="all").ttl_start == 2
    assert AodvParams().active_route_timeout_s == 3.0


@pytest.mark.parametrize(("local_add_ttl", "hops_beyond", "ttl"), [(0, 2, 3), (2, 0, 3), (1, 5, 7)])
def test_6_12_repair_ttl_follows_min_repair_and_local_add_ttl(
    local_add_ttl, hops_beyond, ttl
) -> None:
    """§6.12: the repair RREQ's TTL is "max(MIN_REPAIR_TTL, 0.5 * #hops) + LOCAL_ADD_TTL", with
    MIN_REPAIR_TTL "the last known hop count to the destination" (§10)."""
    r, _ = relay_with_route(
        params=repair_params(local_add_ttl=local_add_ttl), hops_beyond=hops_beyond
    )
    p = fwd_pkt(uid=4)
    (p,) = data_sent(r.handle(0.5, DataReceived(p, 0)))  # the header 1 sent
    ((_, act),) = sent(r.handle(0.6, LinkFailure(2, packet=p)), Rreq)
    assert act.ttl == ttl  # (hops_beyond + 1) + local_add_ttl, 1 hop back to the source


def test_6_12_no_repair_beyond_max_repair_ttl() -> None:
    """§6.12: repair only "if the destination was no farther than MAX_REPAIR_TTL hops away"
    (0.3 * NET_DIAMETER = 10 hops)."""
    r, _ = relay_with_route(params=repair_params(), hops_beyond=10)  # 11 hops
    p = fwd_pkt(uid=4)
    (p,) = data_sent(r.handle(0.5, DataReceived(p, 0)))  # the header 1 sent
    out = r.handle(0.6, LinkFailure(2, packet=p))
    assert not sent(out, Rreq) and 5 in dict(sent(out, Rerr)[0][0].unreachable)


@pytest.mark.parametrize(
    "kw",
    [{}, {"hello_mode": "off"}, {"ttl_increment": 3, "ttl_threshold": 9}, {"rreq_retries": 0}],
)
def test_6_4_router_follows_the_schedule_its_params_document(kw: dict) -> None:
    """§6.4: the ring the router runs is the one ``AodvParams.ring_ttls()`` /
    ``rreq_waits_s()`` document (fresh, and after a lost 3-hop route)."""
    p = AodvParams(**kw)
    r = AodvRouter(0, p)
    sched = discovery_schedule(r, r.handle(0.0, AppSend(pkt())), 0.0)
    assert [t for t, _, _ in sched] == p.ring_ttls()
    assert [w for _, w, _ in sched] == pytest.approx([w * 1000 for w in p.rreq_waits_s()])
    lost = lost_route(3, p)
    sched = discovery_schedule(lost, lost.handle(1.0, AppSend(pkt(uid=2))), 1.0)
    assert [t for t, _, _ in sched] == p.ring_ttls(3)
    assert [w for _, w, _ in sched] == pytest.approx([w * 1000 for w in p.rreq_waits_s(3)])
