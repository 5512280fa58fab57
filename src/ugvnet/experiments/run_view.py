"""Record campaign runs for the animated view: the runs of one cell, re-run with a recorder.

Campaign runs store metrics only. To show one in ``ugvnet view`` (and in the report), pick
the runs of one cell (the protocols of one network size, distribution and (s, d) pair:
same motion, flows and seeds) and re-run them here with
:class:`~ugvnet.netsim.runlog.RunRecorder` and paths on; the metrics come out the same as
the stored ones (the recorder changes nothing). The report then only reads the saved file
(:func:`ugvnet.view.embed.report_view`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ugvnet.errors import InputError
from ugvnet.experiments.expand import RunSpec
from ugvnet.experiments.recorded_run import recorded_run


def cell_runs(runs: list[RunSpec], n_nodes: int, distribution: int, pair: int) -> list[RunSpec]:
    """The runs (one per protocol) of the cell ``(n_nodes, distribution, pair)``."""
    cell = [r for r in runs if (r.n_nodes, r.distribution, r.pair) == (n_nodes, distribution, pair)]
    if not cell:
        raise InputError(
            "cell", (n_nodes, distribution, pair), "a (nodes, distribution, pair) of the campaign"
        )
    return cell


def record_run(spec: RunSpec) -> dict[str, Any]:
    """The saved-run document of ``spec`` (see :func:`recorded_run`)."""
    return recorded_run(spec)[1]


def _record_run_json(run_json: str) -> dict[str, Any]:
    """:func:`record_run` of a run's canonical JSON (what a worker process receives)."""
    return record_run(RunSpec.model_validate_json(run_json))


def record_runs(specs: list[RunSpec], workers: int = 1) -> list[dict[str, Any]]:
    """The saved-run documents of ``specs``, in order (see :func:`record_run`)."""
    with CellRecording(specs, workers) as recording:
        return recording.documents()


class CellRecording:
    """The runs of one cell being recorded: with ``workers`` > 1, in that many worker
    processes from construction on, so the caller can do other work meanwhile (the
    report's figures); otherwise here, when :meth:`documents` is called. Every run is a
    pure function of its specification, so the documents are the same either way.

    ``expected_s`` (optional, one per spec): how long each run is expected to take, e.g.
    its stored campaign run time; the longest are started first, so two workers finish
    the three protocols of a cell together. ``recorded`` (optional): documents already
    recorded, by run id (by the campaign's own runs, :func:`~ugvnet.experiments.runner.
    run_campaign`'s ``record``); only the other specs are run. Use it as a context
    manager: leaving it early kills the workers.
    """

    def __init__(
        self,
        specs: list[RunSpec],
        workers: int = 1,
        expected_s: Sequence[float] | None = None,
        recorded: Mapping[str, dict[str, Any]] | None = None,
    ) -> None:
        from ugvnet.experiments.backends import worker_pool
        from ugvnet.experiments.expand import canonical_json

        self.specs = list(specs)
        self._recorded = dict(recorded or {})
        self._pool = None
        self._futures: dict[int, Any] = {}
        missing = [i for i, spec in enumerate(self.specs) if spec.run_id not in self._recorded]
        workers = min(workers, len(missing))
        if workers > 1:
            self._pool = worker_pool(workers)
            if expected_s is not None:
                missing.sort(key=lambda i: -expected_s[i])
            self._futures = {
                i: self._pool.submit(_record_run_json, canonical_json(self.specs[i]))
                for i in missing
            }

    def documents(self) -> list[dict[str, Any]]:
        """The saved-run documents, in the order of the specifications (waits for them)."""
        docs = []
        for i, spec in enumerate(self.specs):
            if spec.run_id in self._recorded:
                docs.append(self._recorded[spec.run_id])
            elif i in self._futures:
                docs.append(self._futures[i].result())
            else:
                docs.append(record_run(spec))
        self._stop(finished=True)
        return docs

    def _stop(self, finished: bool) -> None:
        from ugvnet.experiments.backends import stop_pool

        if self._pool is not None:
            pool, self._pool = self._pool, None
            stop_pool(pool, finished)

    def __enter__(self) -> CellRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop(finished=False)


def save_cell_view(specs: list[RunSpec], path: str | Path, workers: int = 1) -> Path:
    """Record ``specs`` (in ``workers`` processes) and write them as one saved-run file
    (``ugvnet view`` reads it)."""
    with CellRecording(specs, workers) as recording:
        return save_recording(recording, path)


def save_recording(recording: CellRecording, path: str | Path) -> Path:
    """Wait for ``recording`` and write its documents as one saved-run file."""
    from ugvnet.view.runfile import save_run

    return save_run(path, recording.documents())
