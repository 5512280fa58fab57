"""The §5.1 tracking study as a stored experiment (what `ugvnet reproduce` runs).

The study runs here and its outputs are stored in one folder: ``summary.json`` (every
number), the figures with ``figures.json`` (file and caption of each) and ``record.json``
(which configuration and which code made them). The report only reads that folder.

Reuse follows the campaign store's rule: a stored study is reused when its key - the
configuration hash, the ugvnet version and the source fingerprint - matches; a study made by
other code is rerun, unless the caller keeps it (``reuse_stale``), and the report then marks
it stale.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ugvnet.estimation.config import TrackingConfig
from ugvnet.estimation.study import TrackingStudy, run_tracking_study
from ugvnet.experiments.code_identity import CodeIdentity, current_code

RECORD_FILENAME = "record.json"

#: Writes a study's figures, figures.json and summary.json to a folder.
OutputWriter = Callable[[TrackingStudy, Path], Any]


def config_hash(config: TrackingConfig) -> str:
    """SHA-256 of the configuration's canonical JSON (sorted keys, no whitespace)."""
    text = json.dumps(config.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class TrackingRecord:
    """What ``record.json`` says about the stored study."""

    preset: str
    config_hash: str
    config: dict[str, Any]
    code: CodeIdentity
    elapsed_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "preset": self.preset,
            "config_hash": self.config_hash,
            "config": self.config,
            "ugvnet_version": self.code.version,
            "code_fingerprint": self.code.fingerprint,
            "elapsed_s": self.elapsed_s,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrackingRecord:
        return cls(
            preset=data["preset"],
            config_hash=data["config_hash"],
            config=data["config"],
            code=CodeIdentity(data["ugvnet_version"], data["code_fingerprint"]),
            elapsed_s=float(data["elapsed_s"]),
        )


def load_record(out_dir: str | Path) -> TrackingRecord | None:
    """The stored record, or None when the folder holds no complete study."""
    folder = Path(out_dir)
    path = folder / RECORD_FILENAME
    if not (path.is_file() and (folder / "summary.json").is_file()):
        return None
    try:
        return TrackingRecord.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (ValueError, KeyError, TypeError):
        return None  # an unreadable record is no record: the study is run again


@dataclass(frozen=True)
class TrackingRun:
    """Outcome of :func:`run_stored_tracking`."""

    record: TrackingRecord
    out_dir: Path
    executed: bool
    #: The stored study was made by other code and kept on request.
    stale: bool


def run_stored_tracking(
    config: TrackingConfig,
    preset: str,
    out_dir: str | Path,
    write_outputs: OutputWriter,
    reuse_stale: bool = False,
) -> TrackingRun:
    """Reuse the study stored in ``out_dir`` if its key matches, else run and store it."""
    folder = Path(out_dir)
    code = current_code()
    key = config_hash(config)
    stored = load_record(folder)
    if stored is not None and stored.config_hash == key:
        if stored.code == code:
            return TrackingRun(stored, folder, executed=False, stale=False)
        if reuse_stale:
            return TrackingRun(stored, folder, executed=False, stale=True)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RECORD_FILENAME).unlink(missing_ok=True)  # no record while outputs change
    start = time.perf_counter()
    study = run_tracking_study(config)
    write_outputs(study, folder)
    record = TrackingRecord(
        preset, key, config.model_dump(mode="json"), code, time.perf_counter() - start
    )
    (folder / RECORD_FILENAME).write_text(json.dumps(record.to_json(), indent=2) + "\n")
    return TrackingRun(record, folder, executed=True, stale=False)
