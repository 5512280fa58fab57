"""Is the pooled zero-mean test's rejection a bias or a too-narrow bound? (docs/tracking.md)

    python benchmarks/zero_mean_bias.py [--preset paper] [--estimator ekf] [--batches 4]

Runs ``--batches`` studies of 250 realizations (seeds 100, 101, ...; independent
realizations), and prints per station, over the standardised innovations after the
transient: the pooled mean; Candy's standard error sqrt(var / N) (what the test's bound
uses, N samples as if independent); the batch-means standard error sd(realization means) /
sqrt(R), which holds whatever the correlation within a realization because realizations are
independent; their ratio; the pooled mean in units of each; and 1 + 2 sum rho(1..40), the
factor the serial correlation puts on the variance of a realization's mean.
"""

from __future__ import annotations

import argparse

import numpy as np

from ugvnet.estimation import indices as ix
from ugvnet.estimation.config import load_tracking_config
from ugvnet.estimation.study import run_tracking_study

BATCH = 250
LAGS = 40


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--estimator", default="ekf")
    ap.add_argument("--batches", type=int, default=4)
    args = ap.parse_args()
    means, lagged, total, squares, count = [], 0.0, 0.0, 0.0, 0
    for batch in range(args.batches):
        cfg = load_tracking_config(
            None, preset=args.preset, runs=BATCH, seed=100 + batch, estimators=[args.estimator]
        )
        study = run_tracking_study(cfg)
        result, k0 = study.outcomes[args.estimator].result, study.transient_index
        e = ix.standardized_innovations(result.innovations[:, k0:], result.S[:, k0:])
        means.append(ix.realization_moments(e)[1])
        lagged = lagged + ix.autocovariance_sums(e)[0].sum(axis=0)
        valid = np.isfinite(e)
        total = total + np.where(valid, e, 0.0).sum(axis=(0, 1))
        squares = squares + np.where(valid, e * e, 0.0).sum(axis=(0, 1))
        count = count + valid.sum(axis=(0, 1))
    mean_r = np.concatenate(means)
    pooled = total / count
    candy = np.sqrt((squares / count - pooled**2) / count)
    batch_se = np.nanstd(mean_r, axis=0, ddof=1) / np.sqrt(np.isfinite(mean_r).sum(axis=0))
    rho = lagged[1 : LAGS + 1] / lagged[:1]
    print(f"{args.preset}, {args.estimator}: {mean_r.shape[0]} realizations; samples: {count}")
    rows = {
        "pooled mean": pooled,
        "Candy's standard error": candy,
        "batch-means standard error": batch_se,
        "batch / Candy": batch_se / candy,
        "mean / Candy's": pooled / candy,
        "mean / batch-means": pooled / batch_se,
        f"1 + 2 sum rho(1..{LAGS})": 1 + 2 * rho.sum(axis=0),
    }
    for name, values in rows.items():
        print(f"{name:>28}: " + " ".join(f"{v:8.4f}" for v in values))


if __name__ == "__main__":
    main()
