"""Consistency and efficiency of every estimator on the §5.1 random-command scenario.

Runs the tracking study (:func:`ugvnet.estimation.study.run_tracking_study`) with the random
Markov command that the filters do not know (``command = "unknown"``, ``command_process =
"random"``), 100 realizations of 300 s by default, and prints for each estimator the
time-averaged NEES of x(k|k) after the transient against its 95 % chi^2 band, the fraction of
steps outside the band, the NIS, the position/velocity RMSE and RMSE / sqrt(PCRLB). These are
the numbers quoted in docs/estimators.md.

    python benchmarks/estimator_consistency.py [--runs 100] [--particles 1000]
        [--estimators ekf,ukf,pf,imm,pf-sir] [--seed 2016]
"""

from __future__ import annotations

import os

# One BLAS thread: many tiny matrix products, see bench_estimators.py. Before numpy.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

from ugvnet.estimation.config import load_tracking_config  # noqa: E402
from ugvnet.estimation.study import run_tracking_study  # noqa: E402


def consistency_table(
    runs: int = 100,
    particles: int = 1000,
    estimators: tuple[str, ...] = ("ekf", "ukf", "pf", "imm"),
    seed: int = 2016,
    duration_s: float = 300.0,
) -> dict[str, dict[str, float]]:
    """Per estimator: NEES time average and band, fractions outside, NIS, RMSE, ratios."""
    config = load_tracking_config(
        command="unknown",
        command_process="random",
        runs=runs,
        particles=particles,
        estimators=list(estimators),
        seed=seed,
        duration_s=duration_s,
    )
    study = run_tracking_study(config)
    table = {}
    for name, o in study.outcomes.items():
        s = o.summary
        table[name] = {
            "nees": s["nees"]["time_average"],
            "nees_lower": s["nees"]["lower_median"],
            "nees_upper": s["nees"]["upper_median"],
            "nees_outside": s["nees"]["fraction_outside"],
            "nis": s["nis"]["time_average"],
            "nis_expected": s["nis"]["expected"],
            "pos_rmse_m": s["rmse_after_convergence"]["position_m"],
            "vel_rmse_mps": s["rmse_after_convergence"]["velocity_mps"],
            "pos_ratio": s["rmse_over_sqrt_bound"]["estimator_model"]["position"],
            "vel_ratio": s["rmse_over_sqrt_bound"]["estimator_model"]["velocity"],
            "cost_us_per_step_run": s["cost_per_step_us"],
        }
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--estimators", default="ekf,ukf,pf,imm")
    ap.add_argument("--seed", type=int, default=2016)
    ap.add_argument("--duration", type=float, default=300.0)
    args = ap.parse_args()
    names = tuple(args.estimators.split(","))
    table = consistency_table(args.runs, args.particles, names, args.seed, args.duration)
    print(
        f"§5.1 random unknown command, {args.runs} runs x {args.duration:g} s, seed {args.seed},"
        f" pf particles {args.particles}; after the 50 s transient"
    )
    print(
        f"{'est':<5}{'NEES':>8}{'95% band':>16}{'outside':>9}{'NIS':>7}{'(exp)':>6}"
        f"{'pos m':>9}{'vel m/s':>9}{'pos/√B':>8}{'vel/√B':>8}{'us/step':>9}"
    )
    for name, r in table.items():
        band = f"[{r['nees_lower']:.2f}, {r['nees_upper']:.2f}]"
        print(
            f"{name:<5}{r['nees']:>8.2f}{band:>16}{r['nees_outside']:>9.2f}{r['nis']:>7.2f}"
            f"{r['nis_expected']:>6.1f}{r['pos_rmse_m']:>9.1f}{r['vel_rmse_mps']:>9.2f}"
            f"{r['pos_ratio']:>8.2f}{r['vel_ratio']:>8.2f}{r['cost_us_per_step_run']:>9.1f}"
        )


if __name__ == "__main__":
    main()
