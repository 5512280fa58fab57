"""Network simulator speed: 50/100/125-node, 100 s Random Waypoint runs at 45 m/s with AODV.

For each size it runs the paper's scenario (2000 m x 1500 m, range 250 m, one CBR flow of
4 x 512 B/s) with the default neighbour search ("auto": all pairs below 300 nodes, cells
above), with the cell grid forced, and with the all-pairs baseline (every node is a candidate
receiver of every frame), all in the same process; the three must give identical metrics
(checked). Prints kernel events, receptions, events/s, the wall and CPU time of the whole
``simulate`` call (setup, run, reachability bound) and the ratio baseline / default. The
machine is shared: wall times are noisy, CPU times less so.

    python benchmarks/bench_netsim.py [--nodes 50 100 125] [--duration 100] [--seeds 1] [--repeat 3]
    python benchmarks/bench_netsim.py --profile 100     # cProfile of one 100-node run
    python benchmarks/bench_netsim.py --scaling         # whole AODV runs, N = 100 ... 2000
    python benchmarks/bench_netsim.py --search-scaling  # neighbour search alone, N up to 3200
    python benchmarks/bench_netsim.py --macs [--nodes 50 125] [--channel rician] [--calls]
    python benchmarks/bench_netsim.py --bookkeeping  # SINR PHY: loop, hybrid, vectorised
    python benchmarks/bench_netsim.py --protocols [--nodes 100] [--mac dcf] [--calls]  # vs aodv
    python benchmarks/bench_netsim.py --digests     # result digests, to compare two trees

``--protocols`` runs aodv, locpred and locpred-let on the same scenario (same seed and
link layer, so the same trace and flow) in one process and prints each one's CPU time,
frames on the air, CPU per frame and its CPU ratio to ``aodv`` measured in the same run.
With ``--calls`` it also counts the Python function calls of one more run of each under
``cProfile`` (deterministic, so unlike CPU seconds it does not move with the load of a
shared machine) and their ratio to ``aodv``'s.
LocPred sends a Hello from every node every second (AODV only from nodes on active
routes), so it puts about twice as many frames on the air; the row ``aodv+hellos`` is
AODV with the same Hello traffic (``hello_mode = "all"``, not suppressed by broadcasts).

``--digests`` prints a digest (sha256 of the metrics without machine timings, then the pcap
bytes; first 16 hex digits) of 12 runs at 100 nodes: aodv, locpred and locpred-let under
``ideal`` (100 s) and ``dcf`` (60 s), seed 1 with one flow and seed 2 with three. Run it on
two trees (``PYTHONPATH`` set to each): a speed change must leave every line the same.
``--digests --channel rician`` runs the same 12 on the paper campaign's Rician channel
(where ``dcf`` sums interference from ~1.3 km, its PHY's other code path).

``--macs`` runs the same scenario (same seed, so the same trace and flow) under every MAC
of :mod:`ugvnet.netsim.mac_registry` in one process and prints each one's CPU time, kernel
events, PDR, CPU per frame on the air and its CPU ratio to ``ideal`` measured in the same
run; ``--channel rician`` runs it on the paper campaign's channel (``dcf`` then counts
interference from nodes up to about 1.3 km away). ``--calls`` adds each MAC's Python
function calls (one more run under ``cProfile``, as for ``--protocols``) and their ratio
to ``ideal``'s.

``--bookkeeping`` times the SINR PHY's loop and vectorised bookkeepings
(:class:`~ugvnet.netsim.phy.sinr.SinrPhy`) per frame as the number of nodes a frame reaches
grows, every receiver decoding (where ``VECTOR_MIN_RECEIVERS`` comes from), then whole
``dcf`` runs on the Rician channel under the loop, hybrid and vectorised bookkeeping
(``--protocol``, ``--nodes``, ``--duration``, ``--repeat``; identical results checked):
each one's CPU time, and the PHY's CPU per frame with one run's PHY calls replayed under
each (where ``HYBRID_MIN_RECEIVERS`` comes from).

``--scaling`` runs whole AODV simulations at constant density (100 nodes per 3 km², the
2000 m x 1500 m area grown with N at the same aspect, one CBR flow per 100 nodes, RWP at
45 m/s, 30 s), each in a fresh child process, and prints its CPU time, frames on the air,
CPU per frame and the child's peak resident memory (``ru_maxrss``), with the CPU per frame
relative to the smallest size. Each size runs ``--repeat`` times (each in its own child; the
runs are identical but for timing) and the least CPU time is kept, with the largest peak
memory: a 100-node run costs only about 0.2 s, and on this virtual machine single runs of it
varied by 1.5x, which alone moved the 2000-node ratio between 1.3 and 1.9.

``--search-scaling`` isolates the neighbour search: at the density of 100 nodes in 2000 m x 1500 m
(the area grows with N), 2.5 frame-reach queries per node and second (cell building
included), in time order from random senders over a 20 s RWP trace, with the cell grid and
with all pairs. Per query, the grid's cost stays about flat as N grows while all-pairs grows
with N, so a whole run grows about linearly with nodes x time with the grid and
quadratically without.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import cProfile
import hashlib
import json
import math
import pstats
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ugvnet.mobility.registry import build
from ugvnet.netsim import mac_registry
from ugvnet.netsim.config import SimulationConfig, config_from_dict
from ugvnet.netsim.simulation import simulate
from ugvnet.netsim.topology import PositionTable

VOLATILE = ("wall_s", "events_per_s")


def scenario(
    nodes: int,
    duration_s: float,
    seed: int,
    mac: str = "ideal",
    protocol: str = "aodv",
    params: dict | None = None,
) -> SimulationConfig:
    return config_from_dict(
        {
            "nodes": nodes,
            "duration_s": duration_s,
            "seed": seed,
            "link": {"mac": mac},
            "protocol": {"name": protocol, "params": params or {}},
            "mobility": {"model": "rwp", "params": {"speed_mps": 45.0}},
            "traffic": {"pairs": 1},
        }
    )


def timed(cfg: SimulationConfig, search: str, repeat: int) -> tuple[dict, float, float]:
    """Metrics and the best wall and CPU seconds of ``repeat`` runs."""
    walls, cpus = [], []
    for _ in range(repeat):
        wall0, cpu0 = time.perf_counter(), time.process_time()
        metrics = simulate(cfg, neighbour_search=search).metrics
        walls.append(time.perf_counter() - wall0)
        cpus.append(time.process_time() - cpu0)
    return metrics, min(walls), min(cpus)


def scaling(sizes: list[int], duration_s: float = 20.0) -> None:
    """Neighbour-search cost per frame at constant density, grid against all pairs."""
    print(
        f"{'nodes':>6} {'area km2':>8} {'grid us/query':>14} {'all-pairs us/query':>19} "
        f"{'ratio':>6}"
    )
    for n in sizes:
        scale = math.sqrt(n / 100.0)
        area = (0.0, 2000.0 * scale, 0.0, 1500.0 * scale)
        mob = build("rwp", n, area, duration_s, np.random.default_rng(1))
        rng = np.random.default_rng(2)
        queries = int(2.5 * n * duration_s)
        times = np.sort(rng.uniform(0.0, duration_s, queries)).tolist()  # frames in time order
        senders = rng.integers(0, n, queries).tolist()
        cost = {}
        for search in ("grid", "all"):
            table = PositionTable(mob, duration_s, 0.1, 250.0, search)
            t0 = time.process_time()
            for t, s in zip(times, senders, strict=True):
                table.in_reach(s, t, 250.0)
            cost[search] = (time.process_time() - t0) / queries * 1e6
        print(
            f"{n:6d} {3.0 * scale**2:8.1f} {cost['grid']:14.1f} {cost['all']:19.1f} "
            f"{cost['all'] / cost['grid']:6.2f}"
        )


#: The child process of :func:`whole_run_scaling`: one run, its CPU and peak memory.
_SCALING_CHILD = """
import json, resource, sys, time
sys.path.insert(0, {bench_dir!r})
from bench_netsim import scaled_scenario
from ugvnet.netsim.simulation import simulate
cfg = scaled_scenario({nodes}, {duration_s}, {seed})
cpu0 = time.process_time()
metrics = simulate(cfg).metrics
cpu = time.process_time() - cpu0
peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
print(json.dumps({{"cpu_s": cpu, "frames": metrics["frames_on_air"], "pdr": metrics["pdr"],
                  "events": metrics["events"], "peak_mib": peak_kib / 1024}}))
"""


def scaled_scenario(nodes: int, duration_s: float, seed: int) -> SimulationConfig:
    """The paper's scenario at 100 nodes per 3 km² with one flow per 100 nodes."""
    scale = math.sqrt(nodes / 100.0)
    return config_from_dict(
        {
            "nodes": nodes,
            "duration_s": duration_s,
            "seed": seed,
            "area": {"width_m": 2000.0 * scale, "height_m": 1500.0 * scale},
            "protocol": {"name": "aodv"},
            "mobility": {"model": "rwp", "params": {"speed_mps": 45.0}},
            "traffic": {"pairs": max(1, round(nodes / 100))},
        }
    )


def whole_run_scaling(sizes: list[int], duration_s: float, seed: int, repeat: int) -> None:
    """CPU per frame on the air and peak memory of whole AODV runs at constant density, the
    least CPU time of ``repeat`` runs per size (each in a fresh process)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    print(
        f"{'nodes':>6} {'km2':>5} {'flows':>5} {'events':>9} {'frames':>8} {'cpu s':>8} "
        f"{'us/frame':>8} {'x 1st':>6} {'peak MiB':>8} {'pdr':>5}"
    )
    first = None
    for n in sizes:
        code = _SCALING_CHILD.format(
            bench_dir=str(Path(__file__).parent), nodes=n, duration_s=duration_s, seed=seed
        )
        runs = [
            json.loads(
                subprocess.run(
                    [sys.executable, "-c", code], capture_output=True, text=True, check=True
                ).stdout
            )
            for _ in range(max(1, repeat))
        ]
        r = dict(min(runs, key=lambda run: run["cpu_s"]))
        r["peak_mib"] = max(run["peak_mib"] for run in runs)  # the worst of the runs
        per_frame = r["cpu_s"] / r["frames"] * 1e6
        first = per_frame if first is None else first
        print(
            f"{n:6d} {3.0 * n / 100:5.0f} {max(1, round(n / 100)):5d} {r['events']:9d} "
            f"{r['frames']:8d} {r['cpu_s']:8.2f} {per_frame:8.1f} {per_frame / first:6.2f} "
            f"{r['peak_mib']:8.0f} {r['pdr']:5.2f}",
            flush=True,
        )


def mac_costs(
    sizes: list[int],
    duration_s: float,
    seeds: int,
    repeat: int,
    channel: str = "unit-disk",
    calls: bool = False,
) -> None:
    """CPU time of every registered MAC on the same runs, and its ratio to ``ideal``; with
    ``calls``, also the Python function calls of one more run of each and their ratio."""
    names = ["ideal"] + [m for m in mac_registry.available() if m != "ideal"]

    def config(nodes: int, duration: float, seed: int, mac: str) -> SimulationConfig:
        raw = scenario(nodes, duration, seed, mac).model_dump()
        raw["channel"]["model"] = channel
        return config_from_dict(raw)

    print(
        f"{'nodes':>5} {'seed':>4} {'mac':>6} {'events':>8} {'cpu s':>7} {'x ideal':>8} "
        f"{'pdr':>5} {'frames':>7} {'us/frame':>8}" + (f" {'calls':>10} {'x ideal':>8}" * calls)
    )
    for nodes in sizes:
        for seed in range(1, seeds + 1):
            simulate(config(nodes, 5.0, seed, "dcf"))  # warm imports and caches
            cfgs = [config(nodes, duration_s, seed, mac) for mac in names]
            # every run timed before any is profiled (as protocol_costs)
            timings = [timed(cfg, "auto", repeat) for cfg in cfgs]
            counts = [python_calls(cfg) for cfg in cfgs] if calls else []
            base = timings[0][2]
            for i, (mac, (metrics, _wall, cpu)) in enumerate(zip(names, timings, strict=True)):
                frames = metrics["frames_on_air"]
                extra = f" {counts[i]:10d} {counts[i] / counts[0]:8.2f}" if calls else ""
                print(
                    f"{nodes:5d} {seed:4d} {mac:>6} {metrics['events']:8d} {cpu:7.2f} "
                    f"{cpu / base:8.2f} {metrics['pdr']:5.2f} {frames:7d} "
                    f"{cpu / frames * 1e6:8.1f}{extra}",
                    flush=True,
                )


def bookkeeping_costs(sizes: list[int], frames: int = 2000, repeat: int = 5) -> None:
    """CPU per frame (start + end, neighbour search included) of the SINR PHY's loop and
    vectorised bookkeeping when every frame reaches ``k`` nodes (static nodes within range
    of each other, one frame at a time, so every receiver locks onto it and decodes it)."""
    from ugvnet.mobility.static import StaticMobility
    from ugvnet.netsim.channel import build_channel
    from ugvnet.netsim.config import ChannelConfig, PhyConfig
    from ugvnet.netsim.phy.sinr import SinrPhy

    channel = build_channel(ChannelConfig())
    print(f"{'receivers':>9} {'loop us':>8} {'vector us':>9}")
    for k in sizes:
        pos = np.random.default_rng(k).uniform(0.0, 150.0, size=(k + 1, 2))
        cost = {}
        for bookkeeping in ("loop", "vector"):
            topo = PositionTable(StaticMobility(pos, 1e6), 1e6, 1.0, 250.0, search="all")
            phy = SinrPhy(topo, channel, PhyConfig(), np.random.default_rng(1), bookkeeping)
            best, t = math.inf, 0.0
            for _ in range(repeat):
                cpu0 = time.process_time()
                for i in range(frames):
                    sig, _busy = phy.start(i % (k + 1), t, t + 1e-4, 1e6, None)
                    phy.end(sig)
                    t += 2e-4
                best = min(best, (time.process_time() - cpu0) / frames * 1e6)
            cost[bookkeeping] = best
        print(f"{k:9d} {cost['loop']:8.1f} {cost['vector']:9.1f}")


@contextlib.contextmanager
def forced_bookkeeping(form: str) -> Iterator[None]:
    """Every :class:`~ugvnet.netsim.phy.sinr.SinrPhy` built inside uses bookkeeping ``form``."""
    from ugvnet.netsim.phy import sinr

    init = sinr.SinrPhy.__init__

    def forced(self, *args, **kwargs):
        init(self, *args, **kwargs, bookkeeping=form)

    sinr.SinrPhy.__init__ = forced  # type: ignore[method-assign]
    try:
        yield
    finally:
        sinr.SinrPhy.__init__ = init  # type: ignore[method-assign]


def recorded_phy_calls(cfg: SimulationConfig) -> tuple[dict, list[tuple]]:
    """One run of ``cfg``: what its PHY was built from (the generator as it was then) and
    its ``start`` (sender, t, t_end, rate, serial) and ``end`` (serial,) calls, in order."""
    from ugvnet.netsim.phy import sinr

    init, start, end = sinr.SinrPhy.__init__, sinr.SinrPhy.start, sinr.SinrPhy.end
    made: dict = {}
    calls: list[tuple] = []

    def recorded_init(self, topology, channel, config, rng, *args, **kwargs):
        made.update(topology=topology, channel=channel, config=config, rng=copy.deepcopy(rng))
        init(self, topology, channel, config, rng, *args, **kwargs)

    def recorded_start(self, sender, t, t_end, rate_bps, info):
        sig, busy = start(self, sender, t, t_end, rate_bps, info)
        calls.append((sender, t, t_end, rate_bps, sig.serial))
        return sig, busy

    def recorded_end(self, sig):
        calls.append((sig.serial,))
        return end(self, sig)

    sinr.SinrPhy.__init__ = recorded_init  # type: ignore[method-assign]
    sinr.SinrPhy.start, sinr.SinrPhy.end = recorded_start, recorded_end  # type: ignore[method-assign]
    try:
        simulate(cfg)
    finally:
        sinr.SinrPhy.__init__, sinr.SinrPhy.start, sinr.SinrPhy.end = init, start, end  # type: ignore[method-assign]
    return made, calls


def replayed_us_per_frame(made: dict, calls: list[tuple], form: str) -> float:
    """CPU us per frame of the PHY alone: ``calls`` replayed on a fresh PHY under ``form``."""
    from ugvnet.netsim.phy.sinr import SinrPhy

    phy = SinrPhy(
        made["topology"], made["channel"], made["config"], copy.deepcopy(made["rng"]), form
    )
    on_air = {}
    cpu0 = time.process_time()
    for c in calls:
        if len(c) > 1:
            on_air[c[4]] = phy.start(c[0], c[1], c[2], c[3], None)[0]
        else:
            phy.end(on_air.pop(c[0]))
    return (time.process_time() - cpu0) / max(1, len(calls) // 2) * 1e6


def bookkeeping_runs(
    sizes: list[int], duration_s: float, repeat: int, protocol: str, channel: str = "rician"
) -> None:
    """Whole ``dcf`` runs under each bookkeeping (the same results, checked; CPU s, best of
    ``repeat``), and the PHY's own cost per frame: one run's ``start``/``end`` calls
    replayed on a fresh PHY under each bookkeeping (best of ``repeat``, alternating). On
    the Rician channel most receivers of a frame only add interference, which the loop does
    cheaply, so its crossover with the array forms lies higher than
    :func:`bookkeeping_costs` shows. ``reached``: the mean number of nodes a node reaches
    at t = 0, which ``bookkeeping="auto"`` compares with its thresholds; ``auto``: its
    choice."""
    from ugvnet.netsim.phy.sinr import SinrPhy

    forms = ["loop", "hybrid", "vector"] if channel == "rician" else ["loop", "vector"]
    print(
        f"{'nodes':>5} {'protocol':>11} {'reached':>7} {'frames':>6} "
        + " ".join(f"{f + ' cpu s':>12}" for f in forms)
        + " "
        + " ".join(f"{f + ' us/frame':>15}" for f in forms)
        + f" {'auto':>6}"
    )
    for nodes in sizes:
        raw = scenario(nodes, duration_s, 1, "dcf", protocol).model_dump()
        raw["channel"]["model"] = channel
        cfg = config_from_dict(raw)
        cpu, kept = {}, []
        for form in forms:
            with forced_bookkeeping(form):
                metrics, _wall, cpu[form] = timed(cfg, "auto", repeat)
            kept.append({k: v for k, v in metrics.items() if k not in VOLATILE})
        assert all(k == kept[0] for k in kept), "the bookkeepings disagree"
        made, calls = recorded_phy_calls(cfg)
        per_frame = {form: math.inf for form in forms}
        for _ in range(repeat):
            for form in forms:
                per_frame[form] = min(per_frame[form], replayed_us_per_frame(made, calls, form))
        auto = SinrPhy(made["topology"], made["channel"], made["config"], np.random.default_rng(0))
        print(
            f"{nodes:5d} {protocol:>11} {auto._mean_reached(made['topology']):7.1f} "
            f"{len(calls) // 2:6d} "
            + " ".join(f"{cpu[f]:12.2f}" for f in forms)
            + " "
            + " ".join(f"{per_frame[f]:15.1f}" for f in forms)
            + f" {auto.bookkeeping:>6}",
            flush=True,
        )


def python_calls(cfg: SimulationConfig) -> int:
    """Python function calls of one run (``cProfile``; the same for the same code and seed).

    Summed over the profiler's raw entries, one per code object: ``pstats`` keys functions
    by (file, line, name), under which every generated dataclass ``__init__`` is
    ``<string>:1(__init__)``, so its ``total_calls`` keeps only one of them."""
    prof = cProfile.Profile()
    prof.runcall(simulate, cfg)
    return sum(entry.callcount for entry in prof.getstats())


def protocol_costs(
    sizes: list[int], duration_s: float, seeds: int, repeat: int, mac: str, calls: bool = False
) -> None:
    """CPU time of aodv, locpred and locpred-let on the same runs, and the ratio to aodv;
    with ``calls``, also their Python function calls and the ratio to aodv's."""
    # the fourth row: AODV sending LocPred's Hello traffic (every node, every second)
    all_hellos = {"hello_mode": "all", "hello_suppressed_by_broadcast": False}
    runs = (
        ("aodv", "aodv", None),
        ("locpred", "locpred", None),
        ("locpred-let", "locpred-let", None),
        ("aodv+hellos", "aodv", all_hellos),
    )
    print(
        f"{'nodes':>5} {'seed':>4} {'mac':>5} {'protocol':>11} {'cpu s':>7} {'x aodv':>7} "
        f"{'frames':>7} {'us/frame':>8} {'pdr':>5}" + (f" {'calls':>10} {'x aodv':>7}" * calls)
    )
    for nodes in sizes:
        for seed in range(1, seeds + 1):
            for _label, name, params in runs:  # warm imports and caches
                simulate(scenario(nodes, 5.0, seed, mac, name, params))
            cfgs = [scenario(nodes, duration_s, seed, mac, n, p) for _, n, p in runs]
            # every run timed before any is profiled: a cProfile run between timed ones
            # left the later ones slower (aodv+hellos 3.27x instead of 2.55x, idle machine)
            timings = [timed(cfg, "auto", repeat) for cfg in cfgs]
            counts = [python_calls(cfg) for cfg in cfgs] if calls else []
            base, base_calls = timings[0][2], (counts[0] if counts else 1)
            for i, ((label, _name, _params), (metrics, _wall, cpu)) in enumerate(
                zip(runs, timings, strict=True)
            ):
                frames = metrics["frames_on_air"]
                extra = f" {counts[i]:10d} {counts[i] / base_calls:7.2f}" if calls else ""
                print(
                    f"{nodes:5d} {seed:4d} {mac:>5} {label:>11} {cpu:7.2f} {cpu / base:7.2f} "
                    f"{frames:7d} {cpu / frames * 1e6:8.1f} {metrics['pdr']:5.2f}{extra}",
                    flush=True,
                )


def digests(channel: str = "unit-disk") -> None:
    """Metric and pcap digests of the runs listed in the module docstring (``channel``:
    the channel model of every run; the 12 reference lines are the unit disk's)."""
    with tempfile.TemporaryDirectory() as tmp:
        pcap = Path(tmp) / "run.pcap"
        for protocol in ("aodv", "locpred", "locpred-let"):
            for mac, duration_s in (("ideal", 100.0), ("dcf", 60.0)):
                for seed, pairs in ((1, 1), (2, 3)):
                    raw = scenario(100, duration_s, seed, mac, protocol).model_dump()
                    raw["traffic"]["pairs"] = pairs
                    raw["outputs"]["pcap"] = str(pcap)
                    raw["channel"]["model"] = channel
                    metrics = simulate(config_from_dict(raw)).metrics
                    kept = {k: v for k, v in metrics.items() if k not in VOLATILE}
                    h = hashlib.sha256(json.dumps(kept, sort_keys=True).encode())
                    h.update(pcap.read_bytes())
                    print(f"{protocol:>11} {mac:>5} seed {seed}: {h.hexdigest()[:16]}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[50, 100, 125])
    parser.add_argument("--duration", type=float, default=100.0)
    parser.add_argument("--seeds", type=int, default=1, help="seeds 1..S per size")
    parser.add_argument("--repeat", type=int, default=3, help="best of R runs each")
    parser.add_argument("--profile", type=int, default=None, metavar="N")
    parser.add_argument("--scaling", action="store_true", help="whole runs, 100..2000 nodes")
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 200, 500, 1000, 2000])
    parser.add_argument("--scaling-duration", type=float, default=30.0, help="s, --scaling")
    parser.add_argument("--search-scaling", action="store_true", help="neighbour search alone")
    parser.add_argument("--macs", action="store_true", help="cost of every MAC vs ideal")
    parser.add_argument(
        "--channel", default="unit-disk", help="channel model of --macs and --digests"
    )
    parser.add_argument(
        "--bookkeeping", action="store_true", help="SINR PHY: loop, hybrid, vectorised"
    )
    parser.add_argument("--protocols", action="store_true", help="cost of each protocol vs aodv")
    parser.add_argument(
        "--calls", action="store_true", help="--protocols, --macs: count Python calls"
    )
    parser.add_argument("--mac", default="ideal", help="MAC of --protocols and --profile")
    parser.add_argument("--protocol", default="aodv", help="protocol of --profile, --bookkeeping")
    parser.add_argument("--digests", action="store_true", help="result digests of 12 runs")
    args = parser.parse_args()

    if args.digests:
        digests(args.channel)
        return

    if args.protocols:
        protocol_costs(args.nodes, args.duration, args.seeds, args.repeat, args.mac, args.calls)
        return

    if args.bookkeeping:
        bookkeeping_costs([8, 16, 32, 64, 96, 128, 192])
        bookkeeping_runs(args.nodes, args.duration, args.repeat, args.protocol)
        return

    if args.macs:
        mac_costs(args.nodes, args.duration, args.seeds, args.repeat, args.channel, args.calls)
        return

    if args.scaling:
        whole_run_scaling(args.sizes, args.scaling_duration, 1, args.repeat)
        return

    if args.search_scaling:
        scaling([100, 400, 1600, 3200])
        return

    if args.profile:
        cfg = scenario(args.profile, args.duration, 1, args.mac, args.protocol)
        prof = cProfile.Profile()
        prof.runcall(simulate, cfg)
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
        return

    print(
        f"{'nodes':>5} {'seed':>4} {'events':>7} {'rx':>7} {'ev/s':>8} {'wall s':>7} "
        f"{'cpu s':>6} {'grid cpu s':>10} {'all-pairs cpu s':>15} {'all/default':>11} "
        f"{'pdr':>5} {'reach':>5}"
    )
    for nodes in args.nodes:
        for seed in range(1, args.seeds + 1):
            cfg = scenario(nodes, args.duration, seed)
            simulate(scenario(nodes, 5.0, seed))  # warm imports and caches
            default, wall, cpu = timed(cfg, "auto", args.repeat)
            grid, _gwall, gcpu = timed(cfg, "grid", args.repeat)
            brute, _bwall, bcpu = timed(cfg, "all", args.repeat)
            same = [
                {k: v for k, v in m.items() if k not in VOLATILE} for m in (default, grid, brute)
            ]
            assert same[0] == same[1] == same[2], "neighbour searches disagree"
            print(
                f"{nodes:5d} {seed:4d} {default['events']:7d} {default['receptions']:7d} "
                f"{default['events'] / cpu:8.0f} {wall:7.2f} {cpu:6.2f} {gcpu:10.2f} "
                f"{bcpu:15.2f} {bcpu / cpu:11.2f} {default['pdr']:5.2f} "
                f"{default['reachable_frac']:5.2f}"
            )


if __name__ == "__main__":
    main()
