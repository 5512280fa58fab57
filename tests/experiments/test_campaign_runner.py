import json

import pytest

from ugvnet.errors import InputError
from ugvnet.experiments import synthetic
from ugvnet.experiments.backends import (
    DaskBackend,
    ProcessPoolBackend,
    SerialBackend,
    execute_run,
    make_backend,
)
from ugvnet.experiments.expand import canonical_json, expand
from ugvnet.experiments.runner import run_campaign
from ugvnet.experiments.store import ResultStore


def stored(folder) -> list[tuple]:
    """Everything that must not depend on how the campaign was executed."""
    with ResultStore.open_existing(folder) as store:
        return [
            (
                r.run_id,
                r.n_nodes,
                r.distribution,
                r.pair,
                r.protocol,
                r.seed,
                r.status,
                json.dumps(r.metrics, sort_keys=True),
                json.dumps(r.config, sort_keys=True),
            )
            for r in store.records()
        ]


def test_runs_are_pure_functions_of_their_configuration(campaign) -> None:
    run = expand(campaign)[4]
    a = execute_run(canonical_json(run), run.run_id)
    b = execute_run(canonical_json(run), run.run_id)
    assert a.status == "ok" and a.metrics == b.metrics
    assert a.metrics == {k: v for k, v in synthetic.run(run).items() if k != "wall_s"}


def test_resume_skips_finished_runs(campaign, tiny_campaign, tmp_path) -> None:
    first = run_campaign(campaign, tmp_path)
    assert (first.total, first.executed, first.skipped) == (36, 36, 0)
    again = run_campaign(campaign, tmp_path)
    assert (again.executed, again.skipped) == (0, 36)
    sweep = {
        "nodes": [10, 20],
        "protocol.name": ["aodv", "locpred"],
        "distributions": 2,
        "pairs": 3,
    }
    bigger = tiny_campaign(sweep=sweep, duration_s=30.0)
    changed = run_campaign(bigger, tmp_path)
    assert changed.executed == 24  # new duration: new hashes, nothing reused


def test_a_failing_run_is_stored_with_traceback_and_the_campaign_goes_on(
    campaign, tmp_path, monkeypatch
) -> None:
    real = synthetic.run

    def flaky(spec):
        if spec.pair == 1 and spec.protocol == "locpred":
            raise RuntimeError("simulated failure")
        return real(spec)

    monkeypatch.setattr(synthetic, "run", flaky)
    outcome = run_campaign(campaign, tmp_path, SerialBackend())
    assert (outcome.executed, outcome.failed) == (36, 4)
    with ResultStore.open_existing(tmp_path) as store:
        failed = [r for r in store.records() if r.status == "failed"]
    assert len(failed) == 4 and all("simulated failure" in r.error for r in failed)
    # Failed runs are retried on resume; once they succeed the store is complete.
    monkeypatch.setattr(synthetic, "run", real)
    retry = run_campaign(campaign, tmp_path, SerialBackend())
    assert (retry.executed, retry.failed) == (4, 0)


def test_serial_process_pool_and_dask_give_identical_results(campaign, tmp_path) -> None:
    run_campaign(campaign, tmp_path / "serial", SerialBackend())
    pool = ProcessPoolBackend(2)
    run_campaign(campaign, tmp_path / "pool", pool)
    dask = DaskBackend("local:2")
    try:
        assert dask.workers == 2
        run_campaign(campaign, tmp_path / "dask", dask)
    finally:
        dask.close()
    reference = stored(tmp_path / "serial")
    assert len(reference) == 36
    assert stored(tmp_path / "pool") == reference
    assert stored(tmp_path / "dask") == reference


def test_backend_options_are_validated() -> None:
    with pytest.raises(InputError, match="jobs"):
        make_backend(jobs=0)
    with pytest.raises(InputError, match="local:N"):
        make_backend(dask="local:zero")
    assert isinstance(make_backend(jobs=1), SerialBackend)
    assert make_backend(jobs=3).workers == 3
