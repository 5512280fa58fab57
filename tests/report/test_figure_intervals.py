"""No interval in any network figure leaves its metric's range (PDR in [0, 1], delay >= 0).

The data are made to sit at the edges: most pairs deliver everything (PDR 1) or have a tiny
delay, a few do much worse - where a symmetric t-interval pokes out of the range.
"""

import numpy as np
from matplotlib.collections import LineCollection

from ugvnet.experiments import synthetic
from ugvnet.experiments.runner import run_campaign
from ugvnet.experiments.store import ResultStore
from ugvnet.report.aggregate import build_table
from ugvnet.report.network_figures import METRIC_RANGE, network_figures
from ugvnet.report.stats import bootstrap_mean_interval, t_interval


def _plotted_intervals(fig) -> list[tuple[float, float]]:
    """(low, high) of every error bar drawn in ``fig``."""
    out = []
    for ax in fig.axes:
        for coll in ax.collections:
            if isinstance(coll, LineCollection):
                for seg in coll.get_segments():
                    ys = np.asarray(seg)[:, 1]
                    out.append((float(ys.min()), float(ys.max())))
    return out


def test_every_figure_keeps_its_intervals_in_range(paper_shaped_campaign, tmp_path, monkeypatch):
    real = synthetic.run

    def edgy(spec):
        m = real(spec)
        bad = spec.pair == 0  # one pair of each distribution does badly, the others perfectly
        m["pdr"] = 0.2 if bad else 1.0
        m["reachable_frac"] = 1.0
        m["delay_ms_mean_excl_discovery"] = 400.0 if bad else 0.5
        return m

    monkeypatch.setattr(synthetic, "run", edgy)
    run_campaign(paper_shaped_campaign, tmp_path)
    with ResultStore.open_existing(tmp_path) as store:
        records = store.records()
    s = paper_shaped_campaign.sweep
    table = build_table(
        records,
        paper_shaped_campaign.sizes,
        s.distributions,
        s.pairs,
        paper_shaped_campaign.protocols,
        seed=3,
    )
    # The data are at the edge: a t-interval would leave [0, 1] and go below 0 ms.
    pdr = table.metric("pdr", "aodv", 50)[0]
    assert t_interval(pdr).high > 1.0
    assert t_interval(table.metric("delay_ms", "aodv", 50)[0]).low < 0.0

    figures = network_figures(table)
    assert len(figures) == 12
    checked = 0
    for key, f in figures.items():
        low, high = METRIC_RANGE[f.metric]
        intervals = _plotted_intervals(f.figure)
        assert intervals, key
        for lo, hi in intervals:
            assert low - 1e-9 <= lo <= hi <= high + 1e-9, (key, lo, hi)
            checked += 1
        assert "interval" in f.caption, key  # each caption says which interval it shows
    assert checked > 50


def test_bootstrap_interval_is_seeded_and_inside_the_data_range() -> None:
    values = np.array([1.0, 1.0, 1.0, 0.2])
    a = bootstrap_mean_interval(values, np.random.default_rng(1))
    b = bootstrap_mean_interval(values, np.random.default_rng(1))
    assert a == b
    assert 0.2 <= a.low <= a.value <= a.high <= 1.0
    assert a.value == values.mean()
    one = bootstrap_mean_interval([0.7], np.random.default_rng(1))
    assert one.value == 0.7 and not one.finite


def test_importing_the_figure_modules_leaves_the_matplotlib_backend_alone() -> None:
    import os
    import subprocess
    import sys

    code = (
        "import matplotlib; matplotlib.use('svg'); "
        "import ugvnet.report.network_figures, ugvnet.report.tracking_figures, "
        "ugvnet.report.campaign_report; print(matplotlib.get_backend())"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ)
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "svg"
