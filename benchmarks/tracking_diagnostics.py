"""Where the random-truth study's WSSR excess and NEES come from (docs/tracking.md).

    python benchmarks/tracking_diagnostics.py [--seed 2016]

Prints, for the EKF on the ``random-truth`` preset (100 realizations): the window with the
largest mean WSSR / simultaneous threshold and every window above 1; the realizations with
the largest time-averaged NEES after the transient, their closest approach to a station, and
the mean NEES of the others; and the speed-error convergence time on the random-command
track.
"""

from __future__ import annotations

import argparse

import numpy as np

from ugvnet.estimation import indices as ix
from ugvnet.estimation.config import load_tracking_config
from ugvnet.estimation.study import run_tracking_study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=2016)
    ap.add_argument("--top", type=int, default=5, help="realizations with the largest NEES")
    args = ap.parse_args()
    study = run_tracking_study(load_tracking_config(None, "random-truth", seed=args.seed))
    ekf, k0 = study.outcomes["ekf"], study.transient_index
    w = ekf.wssr
    ratio = w.mean_wssr / w.simultaneous_threshold
    ends = study.times_s[k0 + w.window - 1 :]
    print(
        f"WSSR: max mean/threshold {ratio.max():.4f} in the window ending at "
        f"{ends[int(np.argmax(ratio))]:.1f} s; windows >= 1 end at {ends[ratio >= 1].tolist()} s"
    )
    err = study.truth[:, 1 + k0 :] - ekf.result.x_post[:, k0:]
    nees = ix.nees_values(err, ekf.result.P_post[:, k0:]).mean(axis=1)
    order = np.argsort(nees)[::-1]
    pos = study.truth[:, 1 + k0 :][..., [0, 3]]
    closest = np.linalg.norm(pos[:, :, None] - study.stations[None, None], axis=-1).min(axis=(1, 2))
    top = order[: args.top]
    print(
        f"NEES: mean {nees.mean():.2f}; top {args.top} realizations "
        f"{np.round(nees[top], 1).tolist()}"
        f" (closest approach to a station {np.round(closest[top]).tolist()} m); "
        f"the other {nees.size - args.top} average {nees[order[args.top :]].mean():.2f}"
    )
    random_cmd = run_tracking_study(
        load_tracking_config(None, "random-truth", seed=args.seed, command_process="random")
    )
    t = random_cmd.summary["estimators"]["ekf"]["speed_convergence_time_s"]
    print(f"random-command track: speed-error convergence time {t}")


if __name__ == "__main__":
    main()
