"""Event kernel: ugvnet's heap scheduler against SimPy on the same workload.

Workload: ``chains`` independent timer chains (think: one per node); each event schedules
the next of its chain after a pre-drawn random delay (the same delays for every kernel),
until ``events`` events have run. This is the simulator's pattern: callbacks that schedule
callbacks, with no process semantics needed.

SimPy is measured two ways: with bare ``Timeout`` events and callbacks (its fastest path)
and with generator processes (its idiomatic style). Prints events/s and the ratio of ours
to each. Timings are noisy on a shared machine; run it twice.

    python benchmarks/bench_kernel.py [--events 300000] [--chains 100]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import simpy

from ugvnet.netsim.kernel import Kernel


def run_ugvnet(delays: np.ndarray, chains: int) -> tuple[float, int]:
    kernel = Kernel()
    dl = delays.tolist()
    n = len(dl)
    counter = [0]

    def fire(_chain: int) -> None:
        i = counter[0]
        counter[0] = i + 1
        if i < n:
            kernel.schedule(kernel.now + dl[i], fire, _chain)

    for c in range(chains):
        kernel.schedule(0.0, fire, c)
    t0 = time.perf_counter()
    kernel.run()
    return time.perf_counter() - t0, kernel.events_processed


def run_simpy_callbacks(delays: np.ndarray, chains: int) -> tuple[float, int]:
    env = simpy.Environment()
    dl = delays.tolist()
    n = len(dl)
    counter = [0]

    def fire(_event: simpy.events.Event) -> None:
        i = counter[0]
        counter[0] = i + 1
        if i < n:
            env.timeout(dl[i]).callbacks.append(fire)

    for _ in range(chains):
        env.timeout(0.0).callbacks.append(fire)
    t0 = time.perf_counter()
    env.run()
    return time.perf_counter() - t0, counter[0]


def run_simpy_processes(delays: np.ndarray, chains: int) -> tuple[float, int]:
    env = simpy.Environment()
    dl = delays.tolist()
    n = len(dl)
    counter = [0]

    def chain(env: simpy.Environment):
        while True:
            i = counter[0]
            counter[0] = i + 1
            if i >= n:
                return
            yield env.timeout(dl[i])

    for _ in range(chains):
        env.process(chain(env))
    t0 = time.perf_counter()
    env.run()
    return time.perf_counter() - t0, counter[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=300_000)
    parser.add_argument("--chains", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", help="also write the wall times to this JSON file")
    args = parser.parse_args()
    delays = np.random.default_rng(1).exponential(0.01, args.events)
    results = {}
    for name, fn in (
        ("ugvnet Kernel", run_ugvnet),
        ("SimPy timeouts+callbacks", run_simpy_callbacks),
        ("SimPy processes", run_simpy_processes),
    ):
        best = min(fn(delays, args.chains)[0] for _ in range(args.repeat))
        results[name] = best
    ours = results["ugvnet Kernel"]
    print(f"workload: {args.events} events, {args.chains} timer chains, best of {args.repeat}")
    for name, wall in results.items():
        print(
            f"{name:28s} {wall:7.3f} s  {args.events / wall / 1e6:6.2f} M events/s  "
            f"ratio to ugvnet {wall / ours:5.2f}x"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"events": args.events, "wall_s": results}, fh, indent=2)


if __name__ == "__main__":
    main()
