"""Properties over random static and changing graphs, checked against breadth-first search."""

from __future__ import annotations

from collections import deque

from aodv_harness import Net
from hypothesis import given, settings
from hypothesis import strategies as st

from ugvnet.routing.aodv.params import AodvParams


def bfs_distance(adj: dict[int, set[int]], a: int, b: int) -> int | None:
    dist = {a: 0}
    queue = deque([a])
    while queue:
        u = queue.popleft()
        for v in sorted(adj[u]):
            if v not in dist:
                dist[v] = dist[u] + 1
                queue.append(v)
    return dist.get(b)


@st.composite
def graphs(draw, max_nodes: int = 10):
    n = draw(st.integers(2, max_nodes))
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    edges = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=2 * n))
    return n, edges


@settings(max_examples=40, deadline=None)
@given(graphs(), st.data())
def test_single_flow_on_static_graph_uses_shortest_paths_or_reports_no_route(g, data) -> None:
    n, edges = g
    src = data.draw(st.integers(0, n - 1))
    dst = data.draw(st.integers(0, n - 1).filter(lambda x: x != src))
    net = Net(n, edges)
    net.start()
    packets = [net.send(1.0 + 0.25 * k, src, dst) for k in range(6)]
    net.run(40.0)
    d = bfs_distance(net.adj, src, dst)
    if d is None:  # unreachable: every packet dropped, after discovery gave up
        assert net.delivered == []
        assert sorted(reason for *_, reason in net.dropped) == ["no_route"] * len(packets)
    else:  # equal per-hop delays: the first RREQ to arrive took a shortest path
        assert sorted(p.uid for _, _, p in net.delivered) == [p.uid for p in packets]
        assert {p.hops for _, _, p in net.delivered} == {d}


@settings(max_examples=30, deadline=None)
@given(graphs(max_nodes=9), st.data())
def test_no_packet_visits_a_node_twice_while_links_break(g, data) -> None:
    # (the harness only delivers over current links, so every hop is a real link)
    n, edges = g
    mode = data.draw(st.sampled_from(["all", "active-routes", "off"]))
    net = Net(n, edges, AodvParams(hello_mode=mode))
    net.start()
    flows = data.draw(
        st.lists(
            st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda f: f[0] != f[1]),
            min_size=1,
            max_size=3,
        )
    )
    for k in range(12):
        for src, dst in flows:
            net.send(1.0 + 0.3 * k, src, dst)
    cuts = data.draw(st.lists(st.sampled_from(edges), max_size=3)) if edges else []
    t = 1.0
    for a, b in cuts:
        t += 0.7
        net.run(t)
        net.unlink(a, b)
    net.run(30.0)
    for _, node, p in net.delivered:
        assert node == p.dst
        path = p.visited  # the destination records itself too
        assert path[0] == p.src and path[-1] == p.dst
        assert len(set(path)) == len(path), f"loop: {path}"
        assert p.hops == len(path) - 1
    for _, _, p, _ in net.dropped:
        assert len(set(p.visited)) == len(p.visited), f"loop before drop: {p.visited}"
    generated = 12 * len(flows)
    assert len(net.delivered) + len(net.dropped) <= generated  # nothing duplicated
