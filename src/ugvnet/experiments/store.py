"""The result store: one SQLite file (standard library, WAL journal) per output folder.

Each finished run is committed in its own transaction, so a crash (even SIGKILL) loses at
most the runs that were still executing; SQLite's journal keeps the file readable. Rows are
keyed by the run's configuration hash and record the code that made them (ugvnet version and
source fingerprint, :mod:`ugvnet.experiments.code_identity`). A run is reused only when its
whole key matches: configuration hash, version and fingerprint. Rerunning a campaign with
the same code skips every run already stored as ``ok`` (resume); a changed parameter gives a
new hash and a new row; changed code reruns the run and replaces the row (unless the caller
keeps stale runs on purpose, ``--reuse-stale``).

Only the parent process writes (workers return their results to it), so results do not
depend on the backend or on the number of workers.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ugvnet.errors import InputError
from ugvnet.experiments.code_identity import CodeIdentity

STORE_FILENAME = "results.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,
    campaign    TEXT NOT NULL,
    n_nodes     INTEGER NOT NULL,
    distribution INTEGER NOT NULL,
    pair        INTEGER NOT NULL,
    protocol    TEXT NOT NULL,
    seed        INTEGER NOT NULL,
    config_json TEXT NOT NULL,
    status      TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    metrics_json TEXT,
    error       TEXT,
    duration_s  REAL NOT NULL,
    version     TEXT NOT NULL,
    code_fingerprint TEXT
);
CREATE TABLE IF NOT EXISTS campaigns (
    name        TEXT PRIMARY KEY,
    config_json TEXT NOT NULL
);
"""

#: Columns exported next to the flattened metrics: export name -> RunRecord attribute.
BASE_COLUMNS = {
    "run_id": "run_id",
    "campaign": "campaign",
    "n_nodes": "n_nodes",
    "distribution": "distribution",
    "pair": "pair",
    "protocol": "protocol",
    "seed": "seed",
    "status": "status",
    "run_time_s": "duration_s",
    "version": "version",
    "code_fingerprint": "code_fingerprint",
}


@dataclass(frozen=True)
class RunRecord:
    """One stored run."""

    run_id: str
    campaign: str
    n_nodes: int
    distribution: int
    pair: int
    protocol: str
    seed: int
    config: dict[str, Any]
    status: str
    metrics: dict[str, Any] | None
    error: str | None
    duration_s: float
    version: str
    #: SHA-256 of the package source that produced the run; None in stores written before
    #: fingerprints were recorded (such runs count as made by other code).
    code_fingerprint: str | None = None

    def made_by(self, code: CodeIdentity) -> bool:
        """True when ``code`` (version and fingerprint) produced this run."""
        return self.version == code.version and self.code_fingerprint == code.fingerprint


class ResultStore:
    """SQLite result store at ``folder/results.sqlite`` (created on first use)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / STORE_FILENAME
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=NORMAL")
            self._conn.executescript(_SCHEMA)
            columns = {row[1] for row in self._conn.execute("PRAGMA table_info(runs)")}
            if "code_fingerprint" not in columns:  # a store from before fingerprints
                self._conn.execute("ALTER TABLE runs ADD COLUMN code_fingerprint TEXT")
        except (OSError, sqlite3.DatabaseError) as exc:
            raise InputError("out", str(self.path), f"a writable result store ({exc})") from None

    @classmethod
    def open_existing(cls, folder: str | Path) -> ResultStore:
        """Open a store that must already exist (for export and reports)."""
        path = Path(folder) / STORE_FILENAME
        if not path.is_file():
            raise InputError(
                "out", str(folder), f"a campaign output folder containing {STORE_FILENAME}"
            )
        return cls(folder)

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def record_campaign(self, name: str, config: dict[str, Any]) -> None:
        """Remember the campaign configuration (for the report)."""
        with self._conn:
            self._conn.execute("BEGIN")
            self._conn.execute(
                "INSERT OR REPLACE INTO campaigns (name, config_json) VALUES (?, ?)",
                (name, json.dumps(config, sort_keys=True)),
            )

    def campaign_config(self, name: str) -> dict[str, Any] | None:
        row = self._conn.execute(
            "SELECT config_json FROM campaigns WHERE name = ?", (name,)
        ).fetchone()
        return json.loads(row[0]) if row else None

    def finished_ids(self, code: CodeIdentity | None = None) -> set[str]:
        """Run ids stored with status ``ok`` (failed runs are retried on resume); with
        ``code``, only those that this code produced (the others are stale)."""
        sql = "SELECT run_id FROM runs WHERE status = 'ok'"
        args: tuple[Any, ...] = ()
        if code is not None:
            sql += " AND version = ? AND code_fingerprint = ?"
            args = (code.version, code.fingerprint)
        return {r[0] for r in self._conn.execute(sql, args)}

    def put(
        self,
        *,
        run_id: str,
        campaign: str,
        coordinates: tuple[int, int, int, str],
        seed: int,
        config: dict[str, Any],
        status: str,
        metrics: dict[str, Any] | None,
        error: str | None,
        duration_s: float,
        code: CodeIdentity,
    ) -> None:
        """Store one run in its own transaction (replacing an earlier failed attempt or a
        run made by other code)."""
        n_nodes, distribution, pair, protocol = coordinates
        with self._conn:
            self._conn.execute("BEGIN IMMEDIATE")
            self._conn.execute(
                "INSERT OR REPLACE INTO runs (run_id, campaign, n_nodes, distribution, pair, "
                "protocol, seed, config_json, status, metrics_json, error, duration_s, version, "
                "code_fingerprint) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    run_id,
                    campaign,
                    n_nodes,
                    distribution,
                    pair,
                    protocol,
                    seed,
                    json.dumps(config, sort_keys=True),
                    status,
                    None if metrics is None else json.dumps(metrics, sort_keys=True),
                    error,
                    duration_s,
                    code.version,
                    code.fingerprint,
                ),
            )

    def records(
        self,
        run_ids: Iterable[str] | None = None,
        campaign: str | None = None,
        current: CodeIdentity | None = None,
    ) -> list[RunRecord]:
        """Stored runs sorted by (N, distribution, pair, protocol); optionally filtered by
        id, campaign, and ``current``: only runs that this code produced."""
        sql = f"SELECT {_COLUMNS} FROM runs"
        where, args = [], []
        if campaign is not None:
            where.append("campaign = ?")
            args.append(campaign)
        if current is not None:
            where.append("version = ? AND code_fingerprint = ?")
            args += [current.version, current.fingerprint]
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY n_nodes, distribution, pair, protocol, run_id"
        wanted = None if run_ids is None else set(run_ids)
        out = []
        for row in self._conn.execute(sql, tuple(args)):
            if wanted is not None and row[0] not in wanted:
                continue
            out.append(_record(row))
        return out

    def __iter__(self) -> Iterator[RunRecord]:
        return iter(self.records())


_COLUMNS = (
    "run_id, campaign, n_nodes, distribution, pair, protocol, seed, config_json, status, "
    "metrics_json, error, duration_s, version, code_fingerprint"
)


def _record(row: tuple[Any, ...]) -> RunRecord:
    (rid, camp, n, dist, pair, proto, seed, cfg, status, metrics, error, dur, ver, fp) = row
    return RunRecord(
        run_id=rid,
        campaign=camp,
        n_nodes=n,
        distribution=dist,
        pair=pair,
        protocol=proto,
        seed=seed,
        config=json.loads(cfg),
        status=status,
        metrics=None if metrics is None else json.loads(metrics),
        error=error,
        duration_s=dur,
        version=ver,
        code_fingerprint=fp,
    )


def flatten_metrics(metrics: dict[str, Any] | None, prefix: str = "") -> dict[str, Any]:
    """Nested metric dicts as flat ``a.b`` columns; lists as JSON text."""
    out: dict[str, Any] = {}
    for key, value in (metrics or {}).items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_metrics(value, prefix=f"{name}."))
        elif isinstance(value, list | tuple):
            out[name] = json.dumps(value)
        else:
            out[name] = value
    return out


def export_rows(records: list[RunRecord]) -> tuple[list[str], list[dict[str, Any]]]:
    """Column names and rows (base columns, one ``sweep.<path>`` column per swept setting
    other than N and the protocol, flattened metrics) for CSV/Parquet export.

    A metric whose name collides with a base column is exported as ``metric.<name>``.
    """
    rows = []
    metric_cols: set[str] = set()
    axis_cols: list[str] = []
    for rec in records:
        flat = {
            (f"metric.{k}" if k in BASE_COLUMNS else k): v
            for k, v in flatten_metrics(rec.metrics).items()
        }
        metric_cols.update(flat)
        row = {col: getattr(rec, attr) for col, attr in BASE_COLUMNS.items()}
        # the run's swept values (other than N and the protocol, which have columns)
        for path, value in (rec.config.get("axes") or {}).items():
            if path in ("nodes", "protocol.name"):
                continue
            col = f"sweep.{path}"
            if col not in axis_cols:
                axis_cols.append(col)
            row[col] = json.dumps(value) if isinstance(value, list | dict) else value
        row.update(flat)
        rows.append(row)
    return [*BASE_COLUMNS, *axis_cols, *sorted(metric_cols)], rows


def export_csv(records: list[RunRecord], path: str | Path) -> None:
    """Write ``records`` as CSV (one row per run)."""
    import csv

    columns, rows = export_rows(records)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(rows)


def export_parquet(records: list[RunRecord], path: str | Path) -> None:
    """Write ``records`` as Parquet; needs the optional ``pyarrow`` (``ugvnet[parquet]``)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError(
            "format", "parquet", "csv, or parquet after `pip install ugvnet[parquet]` (pyarrow)"
        ) from None
    columns, rows = export_rows(records)
    table = pa.table({col: [row.get(col) for row in rows] for col in columns})
    pq.write_table(table, str(path))
