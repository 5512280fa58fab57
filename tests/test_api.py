"""The notebook API: ugvnet.simulate / track / campaign and their result objects."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

import ugvnet
from ugvnet.errors import InputError

pd = pytest.importorskip("pandas", reason="pandas is not installed (ugvnet[notebook])")

SRC = Path(__file__).resolve().parents[1] / "src"

#: Five static nodes 200 m apart (range 250 m): a chain 0 - 1 - 2 - 3 - 4.
CHAIN = {
    "nodes": 5,
    "duration_s": 6.0,
    "mobility": {
        "model": "static",
        "params": {"positions": [[0, 0], [200, 0], [400, 0], [600, 0], [800, 0]]},
    },
    "traffic": {"flows": [{"src": 0, "dst": 4}]},
}


def test_simulate_runs_the_configured_scenario() -> None:
    run = ugvnet.simulate(CHAIN, protocol="aodv")
    # CBR 4 packets/s from t = 1 s to 6 s: 20 packets, each over the 4 hops of the chain.
    assert run.metrics["sent"] == 20 and run.metrics["pdr"] == 1.0
    assert run.metrics["hops_max"] == 4
    assert run.config.protocol.name == "aodv" and run.config.nodes == 5


def test_simulate_overrides_and_name_shorthands() -> None:
    run = ugvnet.simulate(CHAIN, duration_s=11.0, protocol="locpred")
    assert run.metrics["sent"] == 40 and run.metrics["protocol"] == "locpred"
    # A different mobility name starts from that model's own defaults (no stale params).
    rwp = ugvnet.simulate(CHAIN, mobility="rwp", seed=4)
    assert rwp.config.mobility.model == "rwp" and rwp.config.mobility.params == {}
    same = ugvnet.simulate(CHAIN, mobility="rwp", seed=4)
    assert same.metrics["received"] == rwp.metrics["received"]


def test_simulate_rejects_bad_input_naming_the_field() -> None:
    with pytest.raises(InputError) as info:
        ugvnet.simulate(nodes=1)
    assert info.value.field == "nodes"
    with pytest.raises(InputError) as info:
        ugvnet.simulate(protocol="dsr")
    assert info.value.field == "protocol.name" and "locpred" in info.value.allowed


def test_simulation_table_and_figure() -> None:
    run = ugvnet.simulate(CHAIN)
    df = run.to_pandas()
    assert len(df) == 1 and df.loc[0, "pdr"] == 1.0
    assert df.loc[0, "drops.no_route"] == run.metrics["drops"]["no_route"]
    fig = run.figure()
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    # Four radio links of the chain (200 m <= 250 m; 400 m is out of range).
    assert len(ax.lines) == 4
    np.testing.assert_array_equal(ax.collections[0].get_offsets()[:, 0], [0, 200, 400, 600, 800])


def test_track_returns_rmse_per_estimator_and_time() -> None:
    study = ugvnet.track(runs=4, duration_s=20.0, transient_s=5.0, estimators=["ekf", "ukf"])
    df = study.to_pandas()
    k = len(study.study.times_s)
    assert len(df) == 2 * k and set(df["estimator"]) == {"ekf", "ukf"}
    ekf = df[df["estimator"] == "ekf"]
    np.testing.assert_array_equal(ekf["position_rmse_m"], study.study.outcomes["ekf"].position_rmse)
    assert isinstance(study.figure(), Figure)
    with pytest.raises(InputError) as info:
        ugvnet.track(runs=0)
    assert info.value.field == "runs"


def test_track_in_summary_store_gives_the_same_rmse_curves() -> None:
    fields = dict(runs=5, duration_s=20.0, transient_s=5.0)
    full = ugvnet.track(**fields).to_pandas()
    summary = ugvnet.track(store="summary", chunk=2, **fields)
    assert summary.study.store == "summary" and summary.study.truth.shape[0] == 1
    np.testing.assert_allclose(
        summary.to_pandas()["position_rmse_m"], full["position_rmse_m"], rtol=1e-12
    )
    assert isinstance(summary.track_figure(), Figure)


def test_campaign_stores_runs_resumes_and_plots(tmp_path) -> None:
    config = {
        "name": "api",
        "duration_s": 20.0,
        "simulator": "ugvnet.experiments.synthetic:run",
        "sweep": {
            "nodes": [10, 20],
            "protocol.name": ["aodv", "locpred", "locpred-let"],
            "distributions": 2,
            "pairs": 2,
        },
    }
    first = ugvnet.campaign(config, tmp_path / "c")
    df = first.to_pandas()
    # 2 sizes x 2 distributions x 2 pairs x 3 protocols, one row each.
    assert len(df) == 24 and first.outcome.executed == 24
    assert sorted(df["protocol"].unique()) == ["aodv", "locpred", "locpred-let"]
    again = ugvnet.campaign(config, tmp_path / "c")
    assert again.outcome.executed == 0 and len(again.to_pandas()) == 24
    pd.testing.assert_frame_equal(again.to_pandas(), df)
    fig = first.figure("pdr")
    assert isinstance(fig, Figure)
    with pytest.raises(InputError):
        first.figure("speed")


def test_importing_the_figures_keeps_the_notebook_backend() -> None:
    code = (
        "import matplotlib; matplotlib.use('svg');"
        "import ugvnet.report.network_figures, ugvnet.report.tracking_figures, ugvnet.api;"
        "print(matplotlib.get_backend())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert out.strip() == "svg"
