"""LocPredRouter driven directly (sans-IO) through a small link harness: Fig. 3 and loops."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ugvnet.routing.aodv.messages import MessageType, Rrep, decode
from ugvnet.routing.aodv.router import AodvRouter
from ugvnet.routing.locpred import LocPredParams, LocPredRouter
from ugvnet.routing.locpred.extensions import PATH_METRIC_TYPE, PathMetric

# Fig. 3 nodes
I, U, V, J, X, Y, Z = range(7)
FIG3_LINKS = [(I, U), (U, V), (V, J), (I, X), (X, Y), (Y, Z), (X, U)]


def fig3(harness_class, late: dict[tuple[int, int], float], params=None):
    """Fig. 3's graph; links in ``late`` come up at the given time (shorter contact)."""
    routers = {a: LocPredRouter(a, params) for a in range(7)}
    h = harness_class(routers)
    for a, b in FIG3_LINKS:
        t = late.get((a, b), 0.0)
        if t == 0.0:
            h.link(a, b)
        else:
            h.at(t, lambda a=a, b=b: h.link(a, b))
    return h


def rreqs_after(h, t0: float) -> list[tuple[float, int]]:
    return [(t, s) for t, s, _, p in h.control_log if t >= t0 and p[0] == MessageType.RREQ]


def test_fig3_longer_path_with_larger_contact_time_is_recorded(harness_class):
    # Link (i, u) comes up at 5 s, (i, x) is there from 0 s: c_ix > c_iu at 10 s.
    h = fig3(harness_class, {(I, U): 5.0})
    h.run(10.0)
    i = h.routers[I]
    assert i.contact(X, h.now) > i.contact(U, h.now) > 0
    h.send_app(I, J, 10.0)
    h.run(12.0)
    assert len(h.delivered) == 1
    rows = {dest: (nh, c) for dest, nh, c in i.routing_rows(h.now)}
    assert rows[J][0] == X  # 4 hops via x instead of 3 via u
    assert rows[J][1] == i.contact(X, h.now)
    assert i.routes.valid(J, h.now).hop_count == 4
    assert [b for _, _, b in h.data_hops[h.delivered[0].uid]] == [X, U, V, J]


def test_fig3_plain_aodv_takes_the_shorter_path(harness_class):
    # Control: the same scenario with AODV (first copy wins) records u.
    routers = {a: AodvRouter(a) for a in range(7)}
    h = harness_class(routers)
    for a, b in FIG3_LINKS:
        h.link(a, b)
    h.run(1.0)
    h.send_app(I, J, 1.0)
    h.run(3.0)
    assert h.routers[I].routes.valid(J, h.now).next_hop == U


def test_fig3_link_break_forwards_to_x_without_rreq(harness_class):
    # (i, u) from 0 s, (i, x) from 5 s and (x, y) from 3 s: i routes via u; x prefers u over y.
    h = fig3(harness_class, {(I, X): 5.0, (X, Y): 3.0})
    h.run(10.0)
    i = h.routers[I]
    for k in range(40):  # 4 packets/s from 10 s to 20 s
        h.send_app(I, J, 10.0 + 0.25 * k)
    h.run(15.0)
    assert i.routes.valid(J, h.now).next_hop == U
    assert i.contact(U, h.now) > i.contact(X, h.now)
    delivered_before = len(h.delivered)
    rreq_sent_before = i.stats["rreq_sent"]
    h.link(I, U, up=False)
    t_break = h.now
    h.run(25.0)
    # Every packet after the break went i -> x -> u -> v -> j, and nobody sent an RREQ.
    assert len(h.delivered) == 40
    assert len(h.delivered) > delivered_before
    assert rreqs_after(h, t_break) == []
    assert i.stats["rreq_sent"] == rreq_sent_before
    assert i.stats["local_forwards"] > 0 and i.stats["discoveries_avoided"] == 1
    late = [p for p in h.delivered if p.created_s > t_break]
    assert late and all(p.visited[:2] == (I, X) for p in late)
    assert all([b for _, _, b in h.data_hops[p.uid]] == [X, U, V, J] for p in late)
    assert not h.dropped


def test_rreq_and_rrep_carry_bottleneck_metric(harness_class):
    h = fig3(harness_class, {(I, U): 5.0})
    h.run(10.5)
    # Contact times while the discovery runs (no Hello is due before 11 s).
    expected = min(
        h.routers[V].contact(J, h.now),
        h.routers[U].contact(V, h.now),
        h.routers[X].contact(U, h.now),
    )
    h.send_app(I, J, 10.5)
    h.run(10.9)
    msgs = [(s, to, decode(p)) for _, s, to, p in h.control_log if p[0] in (1, 2)]
    for _, _, m in msgs:
        if m.hop_count > 0 or isinstance(m, Rrep) and m.dest != m.orig:
            assert [e.type for e in m.extensions] == [PATH_METRIC_TYPE]
    # The RREP that reached i from x carries min contact over j-v, v-u, u-x (each as seen by
    # the receiving end of the link); v answered from its Hello route to j.
    last = [m for s, to, m in msgs if to == I and s == X and isinstance(m, Rrep)][-1]
    got = PathMetric.decode(last.extensions[0].data)
    assert got.contact_samples == expected == 11


def test_destination_window_answers_the_best_copy_not_the_first(harness_class):
    # Diamond s=0 -> a=1 / b=2 -> d=3 with the D flag (only d answers). a's copy reaches d
    # first (lower address, same delays) but (b, d) has the larger contact time.
    params = LocPredParams(destination_only=True)
    routers = {k: LocPredRouter(k, params) for k in range(4)}
    h = harness_class(routers)
    for a, b in [(0, 1), (0, 2), (2, 3)]:
        h.link(a, b)
    h.at(6.0, lambda: h.link(1, 3))
    h.run(9.0)
    d = h.routers[3]
    assert d.contact(2, h.now) > d.contact(1, h.now) > 0
    h.send_app(0, 3, 9.0)
    h.run(11.0)
    assert d.stats["rreq_copies_collected"] == 2
    assert d.routes.valid(0, h.now).next_hop == 2
    assert h.routers[0].routes.valid(3, h.now).next_hop == 2
    assert len(h.delivered) == 1


def test_without_window_first_copy_wins(harness_class):
    params = LocPredParams(destination_only=True, reply_window_s=0.0)
    routers = {k: LocPredRouter(k, params) for k in range(4)}
    h = harness_class(routers)
    for a, b in [(0, 1), (0, 2), (2, 3)]:
        h.link(a, b)
    h.at(6.0, lambda: h.link(1, 3))
    h.run(9.0)
    h.send_app(0, 3, 9.0)
    h.run(11.0)
    assert h.routers[3].stats["rreq_copies_collected"] == 0
    assert h.routers[0].routes.valid(3, h.now).next_hop == 1


def test_failed_bridge_is_reported_back_and_the_source_discovers(harness_class):
    # s=0 - a=1 - d=2 and a dead end s - b=3. After (s, a) breaks, s bridges to b, b has
    # nowhere to go: it drops (link_break/no_route) and its RERR makes s discover after all.
    routers = {k: LocPredRouter(k) for k in range(4)}
    h = harness_class(routers)
    for a, b in [(0, 1), (1, 2), (0, 3)]:
        h.link(a, b)
    h.run(5.0)
    for k in range(8):
        h.send_app(0, 2, 5.0 + 0.25 * k)
    h.run(6.1)
    s = h.routers[0]
    assert s.routes.valid(2, h.now).next_hop == 1
    h.link(0, 1, up=False)
    t_break = h.now
    h.run(8.0)
    assert s.stats["local_forwards"] >= 1
    assert h.routers[3].stats["local_forward_fallbacks"] >= 1
    assert s.stats["local_forward_failures_reported"] == 1
    assert s.stats["discoveries_avoided"] == 0  # the avoided discovery happened after all
    assert [t for t, src in rreqs_after(h, t_break) if src == 0]


def _intermediate_break(harness_class, **params):
    """s=0 - a=1 - b=2 - d=3 with a detour a - c=4 - b; (a, b) breaks at 8 s."""
    routers = {k: LocPredRouter(k, LocPredParams(**params)) for k in range(5)}
    h = harness_class(routers)
    for a, b in [(0, 1), (1, 2), (2, 3), (1, 4), (4, 2)]:
        h.link(a, b)
    h.run(5.0)
    for k in range(24):
        h.send_app(0, 3, 5.0 + 0.25 * k)
    h.run(8.0)
    assert h.routers[1].routes.valid(3, h.now).next_hop == 2
    h.link(1, 2, up=False)
    h.run(12.0)
    return h


@pytest.mark.parametrize("rerr_on_break", [True, False])
def test_intermediate_break_salvages_and_rerr_mode_decides_rediscovery(
    harness_class, rerr_on_break
):
    h = _intermediate_break(harness_class, rerr_on_break=rerr_on_break)
    a = h.routers[1]
    assert a.stats["local_forwards"] >= 1 and a.stats["rerr_avoided"] >= 1
    assert len(h.delivered) == 24  # salvaged via c, or rerouted after the rediscovery
    source_rreqs = [t for t, src in rreqs_after(h, 8.0) if src == 0]
    if rerr_on_break:
        assert a.stats["rerr_sent"] >= 1 and source_rreqs  # the source learnt and rediscovered
    else:
        assert a.stats["rerr_sent"] == 0 and not source_rreqs  # silent; bridged through c
        assert all(p.visited[:3] == (0, 1, 4) for p in h.delivered if p.created_s > 8.1)


def test_source_rediscovery_starts_a_discovery_while_bridging(harness_class):
    # Fig. 3 break with source_rediscovery: i bridges via x and also discovers at once.
    params = LocPredParams(source_rediscovery=True)
    h = fig3(harness_class, {(I, X): 5.0, (X, Y): 3.0}, params)
    h.run(10.0)
    for k in range(20):
        h.send_app(I, J, 10.0 + 0.25 * k)
    h.run(12.0)
    h.link(I, U, up=False)
    h.run(16.0)
    assert h.routers[I].stats["local_forwards"] >= 1
    assert [t for t, src in rreqs_after(h, 12.0) if src == I]
    assert len(h.delivered) == 20


# ----------------------------------------------------------------------------- property
@st.composite
def scenarios(draw):
    n = draw(st.integers(5, 9))
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    initial = draw(st.sets(st.sampled_from(pairs), min_size=n - 1, max_size=len(pairs)))
    changes = draw(
        st.lists(
            st.tuples(st.floats(3.0, 14.0), st.sampled_from(pairs), st.booleans()),
            max_size=12,
        )
    )
    return n, sorted(initial), changes


@settings(max_examples=25, deadline=None)
@given(scenarios())
def test_no_packet_visits_a_node_twice_and_hops_use_existing_links(harness_class, sc):
    n, initial, changes = sc
    routers = {a: LocPredRouter(a, LocPredParams(max_local_hops=n)) for a in range(n)}
    h = harness_class(routers)
    history: list[tuple[float, frozenset]] = []
    for a, b in initial:
        h.link(a, b)
    history.append((0.0, frozenset(h.links)))
    for t, (a, b), up in changes:

        def change(a=a, b=b, up=up):
            h.link(a, b, up)
            history.append((h.now, frozenset(h.links)))

        h.at(t, change)
    packets = [h.send_app(0, n - 1, 2.0 + 0.25 * k) for k in range(50)]
    packets += [h.send_app(n - 1, 1, 2.1 + 0.5 * k) for k in range(25)]
    h.run(18.0)

    def links_at(t):
        cur = history[0][1]
        for ts, s in history:
            if ts <= t:
                cur = s
        return cur

    assert len(packets) == 75
    for hops in h.data_hops.values():  # every packet, delivered or not
        path = [hops[0][1]] + [b for _, _, b in hops]
        assert len(path) == len(set(path)), path
    for p in [*h.delivered, *(q for q, _ in h.dropped)]:  # the headers routers returned
        assert len(p.visited) == len(set(p.visited)), p.visited
        assert p.dst not in p.visited[:-1]
    for p in h.delivered:
        hops = h.data_hops[p.uid]
        assert hops[0][1] == p.src and hops[-1][2] == p.dst
        for (t, a, b), nxt in zip(hops, hops[1:] + [None], strict=True):
            assert frozenset((a, b)) in links_at(t)
            if nxt is not None:
                assert nxt[1] == b  # consecutive: the receiver sends next
        assert [a for _, a, _ in hops] + [p.dst] == list(p.visited)
