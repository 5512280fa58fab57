"""Results record their code: fingerprint, stale runs rerun or kept, and the report says so."""

from __future__ import annotations

import json
import sqlite3

import pytest

from ugvnet.experiments import code_identity
from ugvnet.experiments.code_identity import CodeIdentity, current_code, source_fingerprint
from ugvnet.experiments.store import ResultStore

TINY = """
name = "stale-check"
seed = 5
duration_s = 20.0
nodes = 10
simulator = "ugvnet.experiments.synthetic:run"
[sweep]
"protocol.name" = ["aodv", "locpred"]
distributions = 1
pairs = 2
"""


@pytest.fixture
def fingerprint(monkeypatch):
    """Set the running code's fingerprint: ``fingerprint("a")``; restored afterwards."""

    def use(value: str) -> CodeIdentity:
        monkeypatch.setattr(code_identity, "source_fingerprint", lambda _dir: value * 64)
        current_code.cache_clear()
        return current_code()

    yield use
    current_code.cache_clear()


def test_fingerprint_changes_with_any_source_byte(tmp_path) -> None:
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    first = source_fingerprint(tmp_path)
    assert first == source_fingerprint(tmp_path)  # deterministic
    (tmp_path / "pkg" / "a.py").write_text("x = 2\n")
    assert source_fingerprint(tmp_path) != first
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "notes.txt").write_text("not code")
    assert source_fingerprint(tmp_path) == first  # only .py files count
    # The installed package is hashed once per process.
    assert current_code() is current_code()
    assert len(current_code().fingerprint) == 64


def _store_codes(folder) -> set[str | None]:
    with ResultStore.open_existing(folder) as store:
        return {r.code_fingerprint for r in store.records()}


def test_reproduce_reruns_runs_of_other_code_and_reuse_stale_marks_them(
    tmp_path, fingerprint
) -> None:
    from ugvnet.cli.reproduce import reproduce

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "report"

    def run(reuse_stale: bool = False) -> str:
        index = reproduce(out, jobs=1, campaign_file=cfg, tracking_runs=2, reuse_stale=reuse_stale)
        return index.read_text()

    old = fingerprint("a")
    run()
    assert _store_codes(out / "campaign") == {old.fingerprint}
    assert json.loads((out / "tracking" / "record.json").read_text())["code_fingerprint"] == (
        old.fingerprint
    )

    new = fingerprint("b")
    page = run()  # other code: every run and the tracking study are made again
    assert _store_codes(out / "campaign") == {new.fingerprint}
    assert json.loads((out / "tracking" / "record.json").read_text())["code_fingerprint"] == (
        new.fingerprint
    )
    assert "(stale)" not in page and "Stale:" not in page
    assert new.label() in page and old.label() not in page

    newest = fingerprint("c")
    page = run(reuse_stale=True)  # kept on request, and marked
    assert _store_codes(out / "campaign") == {new.fingerprint}
    assert page.count("(stale)") == 4  # every run: 2 pairs x 2 protocols
    assert "Stale: this study was made by ugvnet " + new.label() in page
    versions = page.split('id="versions"', 1)[1]
    assert new.label() in versions  # the code that produced the shown runs
    assert newest.label() in versions  # and the code running the report


def test_store_without_fingerprints_is_upgraded_and_its_runs_are_stale(tmp_path) -> None:
    with sqlite3.connect(tmp_path / "results.sqlite") as conn:
        conn.execute(
            "CREATE TABLE runs (run_id TEXT PRIMARY KEY, campaign TEXT NOT NULL, n_nodes "
            "INTEGER NOT NULL, distribution INTEGER NOT NULL, pair INTEGER NOT NULL, protocol "
            "TEXT NOT NULL, seed INTEGER NOT NULL, config_json TEXT NOT NULL, status TEXT NOT "
            "NULL, metrics_json TEXT, error TEXT, duration_s REAL NOT NULL, version TEXT NOT "
            "NULL)"
        )
        conn.execute(
            "INSERT INTO runs VALUES ('r1','c',10,0,0,'aodv',1,'{}','ok','{}',NULL,0.0,'0.1')"
        )
    code = CodeIdentity("0.1", "e" * 64)
    with ResultStore(tmp_path) as store:
        assert store.finished_ids() == {"r1"}
        assert store.finished_ids(code) == set()  # no fingerprint: made by other code
        (rec,) = store.records()
        assert rec.code_fingerprint is None and not rec.made_by(code)
        store.put(
            run_id="r2",
            campaign="c",
            coordinates=(10, 0, 1, "aodv"),
            seed=1,
            config={},
            status="ok",
            metrics={},
            error=None,
            duration_s=0.0,
            code=code,
        )
        assert [r.run_id for r in store.records(current=code)] == ["r2"]
        assert store.finished_ids(code) == {"r2"}


def test_results_export_writes_current_runs_unless_all(tmp_path, fingerprint, capsys) -> None:
    from ugvnet.cli.app import main

    old = fingerprint("a")
    with ResultStore(tmp_path) as store:
        for rid, code in (("r1", old), ("r2", CodeIdentity(old.version, "z" * 64))):
            store.put(
                run_id=rid,
                campaign="c",
                coordinates=(10, 0, int(rid[-1]), "aodv"),
                seed=1,
                config={},
                status="ok",
                metrics={"pdr": 0.5},
                error=None,
                duration_s=0.0,
                code=code,
            )
    for extra, count in (([], 1), (["--all"], 2)):
        main(["results", "export", str(tmp_path), "-o", str(tmp_path / "x.csv"), *extra])
        assert f"{count} runs ->" in capsys.readouterr().out
