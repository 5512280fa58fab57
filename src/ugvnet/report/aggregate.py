"""Stored runs -> arrays indexed by (network size, distribution, pair, protocol).

Metrics of the paper (§5.2): PDR, and end-to-end delay *excluding route discovery*
(``delay_ms_mean_excl_discovery``). Each is also divided by the run's reachability bound
(``reachable_frac``: the fraction of send instants at which the destination was reachable),
the best any protocol could deliver on that mobility.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from ugvnet.experiments.store import RunRecord
from ugvnet.report.stats import Estimate, bootstrap_mean_interval, relative_difference

#: Metric name in the report -> key in the simulator's metrics.
METRIC_KEYS = {
    "pdr": "pdr",
    "delay_ms": "delay_ms_mean_excl_discovery",
    "reachable": "reachable_frac",
}

BASELINE = "aodv"


@dataclass
class CampaignTable:
    """Metrics on the grid (sizes, distributions, pairs, protocols); NaN where absent."""

    sizes: list[int]
    distributions: int
    pairs: int
    protocols: list[str]
    mode: str = "paired"
    values: dict[str, np.ndarray] = field(default_factory=dict)
    failed: int = 0
    missing: int = 0
    #: Seed of the bootstrap resamples (the campaign seed): one campaign, one report.
    seed: int = 0

    def _rng(self, *key: object) -> np.random.Generator:
        """The bootstrap stream of one interval, independent of the order they are drawn."""
        return np.random.default_rng([self.seed, zlib.crc32(repr(key).encode())])

    def metric(self, name: str, protocol: str, size: int | None = None) -> np.ndarray:
        """Shape (distributions, pairs) for one size, else (sizes, distributions, pairs)."""
        arr = self.values[name][..., self.protocols.index(protocol)]
        return arr if size is None else arr[self.sizes.index(size)]

    def mean_ci(self, name: str, protocol: str, size: int | None = None) -> Estimate:
        """Mean of the metric over every (distribution, pair) of ``size`` (or all) with its
        percentile-bootstrap 95 % interval (inside the metric's range)."""
        rng = self._rng("mean", name, protocol, size)
        return bootstrap_mean_interval(self.metric(name, protocol, size), rng)

    def per_distribution(self, name: str, protocol: str, size: int) -> list[Estimate]:
        """Figs 7-14: for each spatial distribution, the mean over its pairs with the
        percentile-bootstrap 95 % interval."""
        arr = self.metric(name, protocol, size)
        return [
            bootstrap_mean_interval(arr[d], self._rng("dist", name, protocol, size, d))
            for d in range(self.distributions)
        ]

    @property
    def reach_reference(self) -> str:
        """The series whose reachability bound the figures draw: AODV, else the first."""
        return BASELINE if BASELINE in self.protocols else self.protocols[0]

    def shared_reachability(self) -> bool:
        """Whether every series has the same reachability bound in every run (paired runs
        on the same motion and range; not so when the range or the mobility is swept, or
        in paper mode)."""
        reach = self.values["reachable"]
        return all(
            np.array_equal(reach[..., i], reach[..., 0], equal_nan=True)
            for i in range(1, len(self.protocols))
        )

    def relative(self, name: str, protocol: str, size: int | None = None) -> Estimate:
        """``mean(protocol) / mean(aodv) - 1`` with its paired (or, in paper mode,
        independent-sample) 95 % interval, over ``size`` or every size."""
        y = self.metric(name, protocol, size)
        x = self.metric(name, BASELINE, size)
        return relative_difference(y, x, paired=self.mode == "paired")


def build_table(
    records: list[RunRecord],
    sizes: list[int],
    distributions: int,
    pairs: int,
    protocols: list[str],
    mode: str = "paired",
    run_ids: set[str] | None = None,
    seed: int = 0,
) -> CampaignTable:
    """Fill a :class:`CampaignTable` from stored runs (only ``run_ids`` if given)."""
    protocols = sorted(protocols, key=lambda p: (p != BASELINE, p))
    shape = (len(sizes), distributions, pairs, len(protocols))
    values = {name: np.full(shape, np.nan) for name in (*METRIC_KEYS, "pdr_of_bound")}
    seen = np.zeros(shape, dtype=bool)
    table = CampaignTable(sizes, distributions, pairs, protocols, mode, values, seed=seed)
    for rec in records:
        if run_ids is not None and rec.run_id not in run_ids:
            continue
        if rec.n_nodes not in sizes or rec.protocol not in protocols:
            continue
        if rec.distribution >= distributions or rec.pair >= pairs:
            continue
        idx = (sizes.index(rec.n_nodes), rec.distribution, rec.pair, protocols.index(rec.protocol))
        seen[idx] = True
        if rec.status != "ok" or rec.metrics is None:
            table.failed += 1
            continue
        for name, key in METRIC_KEYS.items():
            value = rec.metrics.get(key)
            values[name][idx] = np.nan if value is None else float(value)
        if rec.metrics.get("sent") == 0:
            values["pdr"][idx] = np.nan  # nothing sent: the PDR is undefined, not 0
        reach = values["reachable"][idx]
        values["pdr_of_bound"][idx] = values["pdr"][idx] / reach if reach > 0 else np.nan
    table.missing = int((~seen).sum())
    return table
