"""The campaign runner: expand, skip what is stored, execute the rest, store each outcome.

Ctrl-C (KeyboardInterrupt) stops cleanly: pending runs are cancelled, runs in progress are
abandoned, every finished run is already committed, and the caller is told how to resume
(run the same command again). One campaign at a time per folder (:func:`folder_lock`).
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Callable, Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ugvnet.errors import InputError
from ugvnet.experiments.backends import Backend, RunOutcome, SerialBackend, resolve_simulator
from ugvnet.experiments.code_identity import current_code
from ugvnet.experiments.config import DEFAULT_SIMULATOR, CampaignConfig
from ugvnet.experiments.expand import RunSpec, canonical_json, expand
from ugvnet.experiments.store import ResultStore
from ugvnet.plugins import Registry

ProgressCallback = Callable[[RunOutcome], None]


@dataclass
class CampaignOutcome:
    """Summary of one invocation of :func:`run_campaign`."""

    out_dir: Path
    total: int
    skipped: int
    executed: int = 0
    failed: int = 0
    interrupted: bool = False
    wall_s: float = 0.0
    backend: str = ""
    runs: list[RunSpec] = field(default_factory=list)
    #: Runs made by other code: rerun (default) or kept (``reuse_stale``).
    stale: int = 0
    reuse_stale: bool = False
    #: Saved-run documents of the runs asked for with ``record`` that ran in this
    #: invocation, by run id (runs already stored ran earlier and have none).
    views: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def done(self) -> int:
        return self.skipped + self.executed


LOCK_FILENAME = "campaign.lock"


@contextmanager
def folder_lock(out_dir: str | Path) -> Iterator[None]:
    """Hold an exclusive lock on the campaign folder ``out_dir`` while running.

    A second campaign on the same folder is refused with :class:`InputError` naming the
    holder's PID. The lock is ``flock`` on ``out_dir/campaign.lock``: the kernel releases
    it when the holder exits, also after kill -9, so a stale lock never blocks a resume.
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILENAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise InputError(
                "--out",
                str(folder),
                f"a folder no other campaign is running in (PID {holder} holds {path})",
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def check_worker_visible(campaign: CampaignConfig) -> None:
    """Refuse a protocol or mobility model that worker processes cannot see.

    Workers know the entry-point plug-ins (:mod:`ugvnet.plugins`) and what importing the
    campaign's simulator module registers; a name registered at run time anywhere else (a
    notebook, a test, ``__main__``) exists only in this process. :class:`InputError`.
    """
    from ugvnet.mobility.registry import MOBILITY_REGISTRY
    from ugvnet.routing.registry import PROTOCOL_REGISTRY

    simulator_module = campaign.simulator.partition(":")[0]
    wanted: list[tuple[str, Registry[Any], str]]
    wanted = [("protocol.name", PROTOCOL_REGISTRY, name) for name in campaign.protocols]
    models = {cell.config.mobility.model for cell in campaign.cells}
    wanted += [("mobility.model", MOBILITY_REGISTRY, name) for name in sorted(models)]
    for field_name, registry, name in wanted:
        if not registry.is_runtime(name):
            continue
        if getattr(registry.get(name), "__module__", None) == simulator_module:
            continue
        raise InputError(
            field_name,
            name,
            f"a {registry.what} that worker processes can load: declare it as an entry point "
            f"in group {registry.group!r} (docs/extending.md) or run with --jobs 1",
        )


def run_campaign(
    campaign: CampaignConfig,
    out_dir: str | Path,
    backend: Backend | None = None,
    on_result: ProgressCallback | None = None,
    on_start: Callable[[int, int], None] | None = None,
    runs: list[RunSpec] | None = None,
    reuse_stale: bool = False,
    record: Collection[str] = (),
) -> CampaignOutcome:
    """Run every run of ``campaign`` not yet stored in ``out_dir/results.sqlite``.

    Parameters
    ----------
    on_start:
        Called once with (total runs, runs already stored) before execution.
    on_result:
        Called in the parent after each outcome has been committed.
    runs:
        The expansion, if the caller already has it (otherwise :func:`expand` is called).
    reuse_stale:
        Keep stored runs made by other code (another version or source fingerprint) instead
        of rerunning them; the report marks them.
    record:
        Run ids whose view (a saved-run document) the same run records as well, returned
        in :attr:`CampaignOutcome.views`; only for the default simulator
        (:data:`~ugvnet.experiments.config.DEFAULT_SIMULATOR`), whose recorded runs give
        the same metrics.
    """
    if record and campaign.simulator != DEFAULT_SIMULATOR:
        raise InputError("simulator", campaign.simulator, f"{DEFAULT_SIMULATOR} to record runs")
    backend = backend or SerialBackend()
    resolve_simulator(campaign.simulator)  # a bad path is the user's mistake: fail before any run
    if not isinstance(backend, SerialBackend):
        check_worker_visible(campaign)
    runs = expand(campaign) if runs is None else runs
    started = time.perf_counter()
    with folder_lock(out_dir), ResultStore(out_dir) as store:
        store.record_campaign(campaign.name, campaign.model_dump(mode="json"))
        code = current_code()
        current = store.finished_ids(code)
        any_code = store.finished_ids()
        by_id = {run.run_id: run for run in runs}
        stale = sum(rid in any_code and rid not in current for rid in by_id)
        finished = any_code if reuse_stale else current
        # Largest networks first: the longest runs start early, which shortens the tail of a
        # parallel campaign. Order never affects results (the store is keyed by run id).
        todo = sorted(
            (run for rid, run in by_id.items() if rid not in finished),
            key=lambda r: (-r.n_nodes, r.coordinates),
        )
        wanted = set(record)
        pending = [(run.run_id, canonical_json(run), run.run_id in wanted) for run in todo]
        outcome = CampaignOutcome(
            out_dir=Path(out_dir),
            total=len(by_id),
            skipped=len(by_id) - len(pending),
            backend=backend.describe(),
            runs=runs,
            stale=stale,
            reuse_stale=reuse_stale,
        )
        if on_start is not None:
            on_start(outcome.total, outcome.skipped)
        results = backend.run(pending)
        try:
            for res in results:
                run = by_id[res.run_id]
                store.put(
                    run_id=res.run_id,
                    campaign=campaign.name,
                    coordinates=run.coordinates,
                    seed=run.seeds.simulation,
                    config=run.model_dump(mode="json"),
                    status=res.status,
                    metrics=res.metrics,
                    error=res.error,
                    duration_s=res.duration_s,
                    code=code,
                )
                outcome.executed += 1
                outcome.failed += res.status != "ok"
                if res.view is not None:
                    outcome.views[res.run_id] = res.view
                if on_result is not None:
                    on_result(res)
        except KeyboardInterrupt:
            outcome.interrupted = True
        finally:
            close = getattr(results, "close", None)
            if close is not None:
                try:
                    close()
                except KeyboardInterrupt:
                    outcome.interrupted = True
    outcome.wall_s = time.perf_counter() - started
    return outcome
