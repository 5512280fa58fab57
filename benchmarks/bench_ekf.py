"""Throughput of the batched EKF against a per-realization loop and FilterPy.

    python benchmarks/bench_ekf.py            # 100 x 600 and 1000 x 600
    python benchmarks/bench_ekf.py --loop-runs 10 --sizes 100x600

Problem: the §5.1 RSSI tracking problem (7 base stations, 6 states, known command). Three
ways to filter R realizations of K steps:

- batched: one :class:`~ugvnet.estimation.ekf.ExtendedKalmanFilter` run on all R at once
  (loop over time only);
- streaming: the same filter's :meth:`~ugvnet.estimation.ekf.ExtendedKalmanFilter.steps`
  on all R at once, means only (``innovation_covariance=False``): it keeps the posterior
  means (R, K, 6), as FilterPy does here, and no covariance beyond the current step;
- loop: the same class called with B = 1, once per realization (what the batching saves);
- FilterPy: ``filterpy.kalman.ExtendedKalmanFilter`` (predict + Joseph-form update), one
  object per realization, when FilterPy is installed.

FilterPy gets the same model: F, Q, B_u (with the same known command), R, and the sensor's
own ``h`` and analytic Jacobian as ``Hx`` and ``HJacobian``, from the same x(0|0), P(0|0),
on the same R realizations as the batched run (``--filterpy-runs`` lowers that, and the
output says so). The per-realization loop of our class is timed on ``--loop-runs``
realizations and scaled (its throughput per step does not depend on R).

What each side stores (printed with the rates): the batched run returns every output of
:class:`~ugvnet.estimation.base.FilterResult` (prior and posterior means and covariances,
innovations and their covariances: about 1.1 MB per step at R = 1000, all of it timed); the
FilterPy loop keeps only the posterior means (R, K, 6), plus one filter object at a time;
the streaming run keeps the same posterior means plus one step's buffers for all R.
Throughput is "filter steps per second" (one realization advanced by one predict + update).
The loop and FilterPy outputs are checked against the batched run so that the three compute
the same thing.

Timings are process CPU time (``time.process_time``, what the ratios use: on a shared,
oversubscribed machine it is far less noisy than wall time) and wall time. For the batched
filter two figures: its first call in a fresh Python process (a child process that builds
the same problem and calls ``run`` once: lazy imports, first-touch page faults of the
output arrays and cache warm-up included, what a user running one study sees) and the best
of ``--repeat`` calls in this process; the same two for the streaming run. FilterPy and the
loop: best of ``--repeat`` (FilterPy of ``--filterpy-repeat``, default 1: one 1000 x 600
pass takes tens of seconds).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

from ugvnet.estimation.ekf import ExtendedKalmanFilter
from ugvnet.estimation.models import gauss_markov_transition
from ugvnet.mobility.gauss_markov import SECTION51_X0, GaussMarkovModel, section51_schedule
from ugvnet.sensing.layouts import default_tracking_layout
from ugvnet.sensing.rssi import RssiSensor

P0 = np.diag([400.0, 15.0, 5.0, 400.0, 15.0, 5.0]) ** 2
TARGET_VS_FILTERPY = 100.0  # issue 2, item 7 (stated for 1000 realizations)
STREAMING_TARGET_VS_FILTERPY = 60.0  # issue 14: streaming EKF, first call, 1000 x 600


def problem(runs: int, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    model = GaussMarkovModel()
    sensor = RssiSensor.create(default_tracking_layout(7), 90.0, eta=3.0, sigma_v_db=4.0)
    x0 = rng.multivariate_normal(SECTION51_X0, P0, size=runs)
    traj = model.simulate(rng, runs, steps, x0, section51_schedule())
    z = sensor.measure(rng, traj.states[:, 1:])
    return gauss_markov_transition(model, "known"), sensor, traj.commands, z


def best_of(repeat: int, fn) -> tuple[float, float, object]:
    """(best CPU seconds, best wall seconds, output) over ``repeat`` calls."""
    cpu, wall, out = np.inf, np.inf, None
    for _ in range(repeat):
        c, w = time.process_time(), time.perf_counter()
        out = fn()
        cpu = min(cpu, time.process_time() - c)
        wall = min(wall, time.perf_counter() - w)
    return cpu, wall, out


def run_filterpy(tr, sensor, commands, z):
    from filterpy.kalman import ExtendedKalmanFilter as FilterPyEKF

    R_runs, K, m = z.shape
    x_post = np.empty((R_runs, K, 6))

    def hjac(x):
        return sensor.jacobian(x[:, 0])

    def hx(x):
        return sensor.h(x[:, 0])[:, None]

    for r in range(R_runs):
        f = FilterPyEKF(dim_x=6, dim_z=m, dim_u=2)
        f.x = np.asarray(SECTION51_X0, dtype=float)[:, None].copy()
        f.P = P0.copy()
        f.F, f.Q, f.B, f.R = tr.F, tr.Q, tr.G, sensor.noise_cov
        for k in range(K):
            f.predict(u=commands[r, k][:, None])
            f.update(z[r, k][:, None], hjac, hx)
            x_post[r, k] = f.x[:, 0]
    return x_post


def run_streaming(ekf: ExtendedKalmanFilter, commands, z) -> np.ndarray:
    """Posterior means (R, K, 6) of :meth:`ExtendedKalmanFilter.steps`, nothing else kept."""
    R, K = z.shape[:2]
    x_post = np.empty((K, 6, R))
    for step in ekf.steps(z, SECTION51_X0, P0, commands, innovation_covariance=False):
        x_post[step.k] = step.x_post
    return np.moveaxis(x_post, -1, 0)


#: The child process of :func:`first_call`: the same problem, one timed call.
_FIRST_CALL = """
import sys, time
sys.path.insert(0, {bench_dir!r})
from bench_ekf import P0, SECTION51_X0, problem, run_streaming
from ugvnet.estimation.ekf import ExtendedKalmanFilter
tr, sensor, commands, z = problem({runs}, {steps})
ekf = ExtendedKalmanFilter(tr, sensor)
c, w = time.process_time(), time.perf_counter()
if {streaming}:
    run_streaming(ekf, commands, z)
else:
    ekf.run(z, SECTION51_X0, P0, commands)
print(time.process_time() - c, time.perf_counter() - w)
"""


def first_call(runs: int, steps: int, streaming: bool = False) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of the batched (or streaming) filter's first call in a
    fresh process."""
    from pathlib import Path

    code = _FIRST_CALL.format(
        bench_dir=str(Path(__file__).parent), runs=runs, steps=steps, streaming=streaming
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    cpu, wall = (float(v) for v in out.split())
    return cpu, wall


def result_bytes(result) -> int:
    """Bytes of the arrays a :class:`FilterResult` holds."""
    fields = ("x_prior", "P_prior", "x_post", "P_post", "innovations", "S")
    return sum(getattr(result, f).nbytes for f in fields)


def bench(
    runs: int, steps: int, loop_runs: int, repeat: int, filterpy_runs: int, filterpy_repeat: int
) -> tuple[dict[str, tuple[float, float]], dict[str, str]]:
    """({method: (CPU-time steps/s, wall-time steps/s)}, {method: what it stores})."""
    tr, sensor, commands, z = problem(runs, steps)
    ekf = ExtendedKalmanFilter(tr, sensor)
    c_first, w_first = first_call(runs, steps)
    c_batch, w_batch, res = best_of(repeat, lambda: ekf.run(z, SECTION51_X0, P0, commands))
    c_sfirst, w_sfirst = first_call(runs, steps, streaming=True)
    c_stream, w_stream, stream_out = best_of(repeat, lambda: run_streaming(ekf, commands, z))
    np.testing.assert_array_equal(stream_out, res.x_post)  # the same filter, bit for bit
    n_loop = min(loop_runs, runs)

    def loop():
        return [
            ekf.run(z[r : r + 1], SECTION51_X0, P0, commands[r : r + 1]).x_post[0]
            for r in range(n_loop)
        ]

    c_loop, w_loop, loop_out = best_of(repeat, loop)
    np.testing.assert_allclose(np.array(loop_out), res.x_post[:n_loop], rtol=1e-9, atol=1e-6)
    stored = result_bytes(res)
    rates = {
        "batched_first_call": (runs * steps / c_first, runs * steps / w_first),
        "batched": (runs * steps / c_batch, runs * steps / w_batch),
        "streaming_first_call": (runs * steps / c_sfirst, runs * steps / w_sfirst),
        "streaming": (runs * steps / c_stream, runs * steps / w_stream),
        "loop": (n_loop * steps / c_loop, n_loop * steps / w_loop),
    }
    stores = {
        "batched_first_call": f"{runs} realizations; stores all FilterResult arrays "
        f"({stored / 1e6:.1f} MB)",
        "batched": f"{runs} realizations; stores all FilterResult arrays ({stored / 1e6:.1f} MB)",
        "streaming_first_call": f"{runs} realizations; stores posterior means only "
        f"({stream_out.nbytes / 1e6:.1f} MB) and one step's buffers",
        "streaming": f"{runs} realizations; stores posterior means only "
        f"({stream_out.nbytes / 1e6:.1f} MB) and one step's buffers",
        "loop": f"{n_loop} realizations, scaled; stores all FilterResult arrays of each",
    }
    try:
        import filterpy  # noqa: F401
    except ImportError:
        print("  FilterPy not installed: skipped")
    else:
        n_fp = min(filterpy_runs, runs) if filterpy_runs > 0 else runs
        c_fp, w_fp, fp_out = best_of(
            filterpy_repeat, lambda: run_filterpy(tr, sensor, commands[:n_fp], z[:n_fp])
        )
        # FilterPy inverts S explicitly; agreement is to round-off amplified over K steps.
        np.testing.assert_allclose(fp_out, res.x_post[:n_fp], rtol=1e-6, atol=1e-3)
        rates["filterpy"] = (n_fp * steps / c_fp, n_fp * steps / w_fp)
        stores["filterpy"] = (
            f"{n_fp} realizations{'' if n_fp == runs else ' (fewer than batched)'}; stores "
            f"posterior means only ({fp_out.nbytes / 1e6:.1f} MB)"
        )
    return rates, stores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="100x600,1000x600", help="RxK list, comma-separated")
    ap.add_argument("--loop-runs", type=int, default=10, help="realizations timed in loops")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--filterpy-runs", type=int, default=0, help="FilterPy realizations (0: as batched)"
    )
    ap.add_argument("--filterpy-repeat", type=int, default=1, help="best of N FilterPy runs")
    ap.add_argument(
        "--json", help="also write the rates to this JSON file (for docs/measured.json)"
    )
    args = ap.parse_args()
    record: dict[str, dict[str, float]] = {}
    for size in args.sizes.split(","):
        runs, steps = (int(v) for v in size.lower().split("x"))
        rates, stores = bench(
            runs, steps, args.loop_runs, args.repeat, args.filterpy_runs, args.filterpy_repeat
        )
        record[f"{runs}x{steps}"] = {
            f"{name}_cpu_steps_per_s": cpu for name, (cpu, _) in rates.items()
        }
        print(f"{runs} realizations x {steps} steps (filter steps per second, CPU | wall):")
        for name, (cpu, wall) in rates.items():
            print(f"  {name:20s} {cpu:12,.0f} | {wall:12,.0f}   {stores[name]}")
        for base in ("loop", "filterpy"):
            if base not in rates:
                continue
            for ours in ("batched_first_call", "batched", "streaming_first_call", "streaming"):
                cpu = rates[ours][0] / rates[base][0]
                wall = rates[ours][1] / rates[base][1]
                print(f"  {ours} / {base} = {cpu:7.1f}x CPU | {wall:7.1f}x wall")
        # The targets are stated for 1000 realizations (issue 2) and 1000 x 600 (issue 14).
        if "filterpy" in rates and runs == 1000:
            ratio = rates["batched_first_call"][0] / rates["filterpy"][0]
            verdict = "met" if ratio >= TARGET_VS_FILTERPY else "NOT met"
            print(
                f"  issue 2 target >= {TARGET_VS_FILTERPY:.0f}x FilterPy (CPU, batched first "
                f"call): {verdict}"
            )
        if "filterpy" in rates and (runs, steps) == (1000, 600):
            ratio = rates["streaming_first_call"][0] / rates["filterpy"][0]
            verdict = "met" if ratio >= STREAMING_TARGET_VS_FILTERPY else "NOT met"
            print(
                f"  issue 14 target >= {STREAMING_TARGET_VS_FILTERPY:.0f}x FilterPy (CPU, "
                f"streaming first call): {verdict}"
            )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(record, fh, indent=2)


if __name__ == "__main__":
    main()
