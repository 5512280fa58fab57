"""Real-time behaviour of ``ugvnet emulate``: timer lateness and Hello-based neighbour
liveness with every router of the run on the emulator's one asyncio loop.

    python benchmarks/bench_live_timers.py                       # 5 and 20 nodes, 30 s each
    python benchmarks/bench_live_timers.py --nodes 20 --duration 300   # the 5-minute soak

Scenario: N static nodes on a grid with 100 m spacing (range 250 m, so each node has 4-11
neighbours), AODV with ``hello_mode = "all"`` (every node sends a Hello every second, as
LocPred does), two CBR flows of 4 packets/s across the grid. Every timer firing of every
router is compared with the instant it was set for (``time.monotonic``); each line shows
the median and 99th percentile of all firings of all nodes together, the 99th percentile of
the worst node, the worst lateness of any timer, and how many neighbours were declared lost
by Hello loss (none is correct: no link ever breaks), with the 1-minute load average before
and after the run (the host may be shared). The first run (5 nodes, ordinary scheduling) is
the baseline of the ratios; all run on the same machine one after another, with the
emulator as an ordinary process and under ``SCHED_RR`` (``--rt-priority``). Needs root
(network namespaces).
"""

from __future__ import annotations

import argparse
import math
import os

from ugvnet.live.emulate import Emulation
from ugvnet.netsim.config import config_from_dict


def grid(n: int, spacing_m: float = 100.0) -> list[list[float]]:
    """``n`` positions row by row on a grid with ``ceil(sqrt(n))`` columns."""
    cols = math.ceil(math.sqrt(n))
    return [[spacing_m * (i % cols), spacing_m * (i // cols)] for i in range(n)]


def run(n: int, duration_s: float, rt_priority: int) -> dict:
    cfg = config_from_dict(
        {
            "nodes": n,
            "duration_s": duration_s,
            "mobility": {"model": "static", "params": {"positions": grid(n)}},
            "protocol": {"name": "aodv", "params": {"hello_mode": "all"}},
            "traffic": {"flows": [{"src": 0, "dst": n - 1}, {"src": n - 1, "dst": 1}]},
        }
    )
    with Emulation(cfg, realtime_priority=rt_priority) as emu:
        m = emu.run()
    return m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", default="5,20", help="comma-separated node counts")
    ap.add_argument("--duration", type=float, default=30.0, help="seconds per run")
    ap.add_argument(
        "--rt-priority", default="0,10", help="comma-separated SCHED_RR priorities (0: off)"
    )
    args = ap.parse_args()
    rows = []
    for prio in (int(x) for x in args.rt_priority.split(",")):
        for n in (int(x) for x in args.nodes.split(",")):
            load_before = os.getloadavg()[0]
            m = run(n, args.duration, prio)
            live = m["live"]
            rows.append((f"{n} nodes, rt {prio}", m, live))
            print(
                f"{n:3d} nodes, rt priority {prio:2d}, {args.duration:g} s: "
                f"load {load_before:.2f}->{os.getloadavg()[0]:.2f}, "
                f"timers {live['timers_fired']}, "
                f"late p50 {live['timer_late_ms_p50']:.2f} ms, "
                f"p99 {live['timer_late_ms_p99']:.2f} ms, "
                f"p99 worst node {live['timer_late_ms_p99_worst_node']:.2f} ms, "
                f"max {live['timer_late_ms_max']:.2f} ms, "
                f"neighbours lost {m['router']['neighbours_lost']}, "
                f"hellos sent {m['router']['hello_sent']}, PDR {m['pdr']:.3f}, "
                f"link tick late max {live['link_tick_late_ms_max']:.1f} ms",
                flush=True,
            )
    base = rows[0][2]["timer_late_ms_p99_worst_node"]
    for name, _, live in rows[1:]:
        ratio = live["timer_late_ms_p99_worst_node"] / base if base else float("nan")
        print(f"p99 lateness ({name}) / ({rows[0][0]}): {ratio:.2f}")


if __name__ == "__main__":
    main()
