"""The tracking study as a stored experiment: reuse, rerun on other code, --reuse-stale."""

from __future__ import annotations

import json

import pytest

from ugvnet.estimation.config import load_tracking_config
from ugvnet.experiments import code_identity
from ugvnet.experiments.code_identity import current_code
from ugvnet.experiments.tracking_run import config_hash, load_record, run_stored_tracking

SMALL = dict(runs=3, duration_s=30.0, transient_s=10.0, wssr_window=5)


def _writer(calls: list):
    def write(study, folder) -> None:
        calls.append(study.config.seed)
        (folder / "summary.json").write_text(json.dumps({"runs": study.config.runs}))
        (folder / "figures.json").write_text("{}")

    return write


@pytest.fixture
def code(monkeypatch):
    def use(value: str):
        monkeypatch.setattr(code_identity, "source_fingerprint", lambda _dir: value * 64)
        current_code.cache_clear()
        return current_code()

    yield use
    current_code.cache_clear()


def test_a_stored_study_is_reused_only_by_the_same_code_and_configuration(tmp_path, code):
    cfg = load_tracking_config(None, "paper", **SMALL)
    calls: list = []
    a = code("a")
    first = run_stored_tracking(cfg, "paper", tmp_path, _writer(calls))
    assert first.executed and not first.stale and first.record.code == a
    assert load_record(tmp_path).config_hash == config_hash(cfg)

    again = run_stored_tracking(cfg, "paper", tmp_path, _writer(calls))
    assert not again.executed and len(calls) == 1  # same key: reused

    other_seed = cfg.model_copy(update={"seed": cfg.seed + 1})
    assert run_stored_tracking(other_seed, "paper", tmp_path, _writer(calls)).executed

    code("b")
    kept = run_stored_tracking(other_seed, "paper", tmp_path, _writer(calls), reuse_stale=True)
    assert not kept.executed and kept.stale and kept.record.code == a
    rerun = run_stored_tracking(other_seed, "paper", tmp_path, _writer(calls))
    assert rerun.executed and rerun.record.code == current_code()
    assert len(calls) == 3


def test_an_unreadable_record_means_no_stored_study(tmp_path) -> None:
    (tmp_path / "summary.json").write_text("{}")
    (tmp_path / "record.json").write_text("{not json")
    assert load_record(tmp_path) is None
