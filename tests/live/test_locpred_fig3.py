"""AODV-LocPred on real packets, paper Fig. 3: when the link (i, u) breaks, node i forwards
the packets locally to x (its neighbour with the next best contact time), which bridges to
u, and the destination j keeps receiving without a new route discovery."""

from __future__ import annotations

from tests.live.conftest import needs_netns

pytestmark = needs_netns

I, U, V, J, X, Y, Z = range(7)
FIG3_LINKS = [(I, U), (U, V), (V, J), (I, X), (X, Y), (Y, Z), (X, U)]
# (i, u) from 0 s, (x, y) from 1 s and (i, x) from 2 s: i routes via u (largest contact
# time) and x prefers u over y. (i, u) breaks at BREAK_S.
LATE = {(X, Y): 1.0, (I, X): 2.0}
START_S = 3.0
BREAK_S = 6.0
#: Hello loss: the neighbour expires ALLOWED_HELLO_LOSS x HELLO_INTERVAL = 2 s after the
#: last Hello, so packets sent in that window go to u and are lost (no link-layer feedback).
DETECT_S = 2.0


def test_fig3_break_delivers_by_local_forwarding_without_rreq(run_id, clean_host):
    from ugvnet.live.emulate import Emulation, scheduled_links
    from ugvnet.netsim.config import config_from_dict

    links = scheduled_links(
        [p for p in FIG3_LINKS if p not in LATE],
        [(t, p, True) for p, t in LATE.items()] + [(BREAK_S, (I, U), False)],
    )
    cfg = config_from_dict(
        {
            "nodes": 7,
            "duration_s": 10.0,
            "protocol": {"name": "locpred"},
            "traffic": {"flows": [{"src": I, "dst": J}], "start_s": START_S},
        }
    )
    with Emulation(cfg, run_id=run_id, links=links) as emu:
        m = emu.run()
    before = [p for _, c, _, p in emu.deliveries if c < BREAK_S]
    assert before and all(p == [I, U, V, J] for p in before)
    late = [(c, p) for _, c, _, p in emu.deliveries if c > BREAK_S + DETECT_S + 0.2]
    # every packet generated once the break is detected arrives, over i -> x -> u -> v -> j
    expected = [t for t in (START_S + k / 4.0 for k in range(28)) if t > BREAK_S + DETECT_S + 0.2]
    assert len(late) == len(expected)
    assert all(p == [I, X, U, V, J] for _, p in late)
    # ... without a new route discovery: only the one at the start
    assert m["route_discoveries"] == 1
    assert m["router"]["local_forwards"] >= len(late)
    assert m["router"]["discoveries_avoided"] == 1
