import csv
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from ugvnet.errors import InputError
from ugvnet.experiments.code_identity import CodeIdentity
from ugvnet.experiments.store import ResultStore, export_csv, export_parquet

CODE = CodeIdentity("0.1", "f" * 64)


def _put(store: ResultStore, run_id: str, status: str = "ok", pdr: float = 0.5) -> None:
    store.put(
        run_id=run_id,
        campaign="c",
        coordinates=(10, 0, int(run_id[-1]), "aodv"),
        seed=3,
        config={"x": 1},
        status=status,
        metrics={"pdr": pdr, "drops": {"queue": 2}, "status": "x"} if status == "ok" else None,
        error=None if status == "ok" else "Traceback: boom",
        duration_s=0.1,
        code=CODE,
    )


def test_round_trip_sorted_and_failed_runs_are_not_finished(tmp_path) -> None:
    with ResultStore(tmp_path) as store:
        _put(store, "r2")
        _put(store, "r1", pdr=0.25)
        _put(store, "r3", status="failed")
        assert store.finished_ids() == {"r1", "r2"}
        recs = store.records()
    assert [r.run_id for r in recs] == ["r1", "r2", "r3"]
    assert recs[0].metrics == {"pdr": 0.25, "drops": {"queue": 2}, "status": "x"}
    assert recs[2].status == "failed" and "boom" in recs[2].error
    with sqlite3.connect(tmp_path / "results.sqlite") as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_later_success_replaces_a_failed_attempt(tmp_path) -> None:
    with ResultStore(tmp_path) as store:
        _put(store, "r1", status="failed")
        _put(store, "r1")
        assert [r.status for r in store.records()] == ["ok"]


def test_store_killed_mid_transaction_is_still_readable(tmp_path) -> None:
    # A writer commits two runs, then dies (os._exit, no cleanup) inside a third
    # transaction; the -wal file is left behind, as after SIGKILL.
    script = textwrap.dedent(
        f"""
        import os
        from ugvnet.experiments.code_identity import CodeIdentity
        from ugvnet.experiments.store import ResultStore
        s = ResultStore({str(tmp_path)!r})
        for rid in ("r1", "r2"):
            s.put(run_id=rid, campaign="c", coordinates=(10, 0, 0, "aodv"), seed=1,
                  config={{}}, status="ok", metrics={{"pdr": 1.0}}, error=None,
                  duration_s=0.0, code=CodeIdentity("v", "f"))
        s._conn.execute("BEGIN IMMEDIATE")
        s._conn.execute("INSERT INTO runs VALUES ('r3','c',10,0,0,'aodv',1,'{{}}','ok',"
                        "'{{}}',NULL,0.0,'v','f')")
        os._exit(9)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 9, proc.stderr
    assert (tmp_path / "results.sqlite-wal").exists()
    with ResultStore.open_existing(tmp_path) as store:
        assert store.finished_ids() == {"r1", "r2"}
        _put(store, "r3")  # and writable again
        assert len(store.records()) == 3


def test_export_csv_flattens_nested_metrics(tmp_path) -> None:
    with ResultStore(tmp_path) as store:
        _put(store, "r1")
        _put(store, "r2", status="failed")
        export_csv(store.records(), tmp_path / "out.csv")
    rows = list(csv.DictReader((tmp_path / "out.csv").open()))
    assert rows[0]["pdr"] == "0.5" and rows[0]["drops.queue"] == "2"
    assert rows[0]["status"] == "ok" and rows[0]["metric.status"] == "x"  # no collision
    assert rows[0]["run_time_s"] == "0.1"
    assert rows[1]["status"] == "failed" and rows[1]["pdr"] == ""


def test_parquet_export_or_a_clear_error_without_pyarrow(tmp_path) -> None:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        with pytest.raises(InputError, match="pyarrow"):
            export_parquet([], tmp_path / "x.parquet")
    else:
        export_parquet([], tmp_path / "x.parquet")
        assert (tmp_path / "x.parquet").exists()


def test_open_existing_requires_a_store(tmp_path) -> None:
    with pytest.raises(InputError, match="results.sqlite"):
        ResultStore.open_existing(tmp_path / "nothing")
