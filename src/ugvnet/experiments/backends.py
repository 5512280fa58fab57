"""Execution backends: serial, a local process pool, and Dask distributed.

A backend only *executes* runs: each task is a run's canonical JSON; the worker rebuilds the
:class:`~ugvnet.experiments.expand.RunSpec`, resolves its ``simulator`` ("module:function"),
calls it and returns a :class:`RunOutcome`. Workers never touch the result store; the parent
writes every outcome, so a campaign gives the same stored results on every backend and for
every worker count (runs are pure functions of their configuration and seeds).
"""

from __future__ import annotations

import ast
import ctypes
import gc
import importlib
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
import types
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from ugvnet.errors import InputError
from ugvnet.processes import process_alive

RunFunction = Callable[[Any], dict[str, Any]]

#: Metric keys that measure the machine, not the simulated network: moved out of the stored
#: metrics (into the run's duration column) so stored results are reproducible.
TIMING_KEYS = ("wall_s", "events_per_s")


def reproducible_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` without the machine-timing keys (:data:`TIMING_KEYS`)."""
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back for one run; ``view``: its saved-run document when the
    task asked for it (:data:`Task`), else None."""

    run_id: str
    status: str  # "ok" or "failed"
    metrics: dict[str, Any] | None
    error: str | None
    duration_s: float
    view: dict[str, Any] | None = None


def resolve_simulator(path: str) -> RunFunction:
    """Import ``"package.module:function"``; InputError if it cannot be found."""
    module_name, _, attr = path.partition(":")
    try:
        fn = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise InputError("simulator", path, f"an importable 'module:function' ({exc})") from None
    if not callable(fn):
        raise InputError("simulator", path, "a callable")
    return fn


def _json_clean(value: Any) -> Any:
    """Metrics as plain JSON types (NumPy scalars/arrays -> Python; NaN/inf -> None)."""
    if isinstance(value, dict):
        return {str(k): _json_clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_clean(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalar or array
        return _json_clean(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def execute_run(run_json: str, run_id: str, record: bool = False) -> RunOutcome:
    """Run one simulation (in a worker); exceptions become a ``failed`` outcome. With
    ``record`` (runs of the default simulator only) the same run also records its view
    (:func:`~ugvnet.experiments.recorded_run.recorded_run`: the same metrics)."""
    from ugvnet.experiments.expand import RunSpec

    start = time.perf_counter()
    try:
        run = RunSpec.model_validate_json(run_json)
        view = None
        if record:
            from ugvnet.experiments.recorded_run import recorded_run

            raw, view = recorded_run(run)
        else:
            raw = resolve_simulator(run.simulator)(run)
        cleaned = _json_clean(reproducible_metrics(dict(raw)))
        return RunOutcome(run_id, "ok", cleaned, None, time.perf_counter() - start, view)
    except Exception:  # noqa: BLE001 - any failure of one run is recorded, the campaign goes on
        return RunOutcome(
            run_id, "failed", None, traceback.format_exc(), time.perf_counter() - start
        )


#: (run_id, run canonical JSON, whether to record the run's view as well)
Task = tuple[str, str, bool]

#: How often a worker checks that the process that started the campaign is still alive (s).
PARENT_POLL_S = 1.0
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _die_with(parent_pid: int) -> None:
    """Worker initializer: never outlive the campaign process, never handle Ctrl-C.

    Ctrl-C in a terminal reaches every process of the foreground group; only the parent
    acts on it (it stops the workers), so workers ignore SIGINT and no worker traceback
    reaches the user. On Linux the kernel kills the worker when its parent (the forkserver,
    which exits with the campaign process) dies (``PR_SET_PDEATHSIG``); everywhere a daemon
    thread also polls the campaign process and exits when it is gone (kill -9 of the
    parent must not leave workers behind)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    prctl = getattr(ctypes.CDLL(None), "prctl", None) if sys.platform.startswith("linux") else None
    if prctl is not None:  # elsewhere the polling thread below covers it alone
        prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)

    def watch() -> None:
        while process_alive(parent_pid):
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="ugvnet-parent-watch", daemon=True).start()


#: A worker's youngest-generation garbage-collection threshold (CPython's default: 700
#: container allocations). A ``locpred-let`` run allocates about 1100 tuples per filter
#: step (each node's estimate, which its router keeps until the next), so with the default
#: a 125-node run collected 358 times young, 32 times middle-aged and twice fully: 0.29 s
#: of its 5 s of CPU; with this threshold, twice young, 0.04 s (``gc.callbacks`` timed with
#: the process clock; ``locpred`` 0.07 -> 0 s, ``aodv`` 0.01 -> 0 s). The cyclic garbage
#: waits a little longer: at most this many objects.
WORKER_GC_THRESHOLD = 50_000


def tune_worker_gc() -> None:
    """Set up a worker process's garbage collector for campaign runs (every backend's
    workers: the process pool's initializer and a Dask worker's setup call this).

    Freeze what is loaded (the preloaded modules, about 1e5 objects) out of the cyclic
    garbage collector, so its full collections during a run stop walking them: 0.15 ->
    0.04 s of a 100-node ``locpred-let`` run (measured with ``gc.callbacks``). Nothing
    frozen is ever garbage. Then raise the young generation's threshold to
    :data:`WORKER_GC_THRESHOLD`. Neither changes a result: runs never depend on when
    memory is reclaimed."""
    gc.freeze()
    gc.set_threshold(WORKER_GC_THRESHOLD, *gc.get_threshold()[1:])


def _init_worker(parent_pid: int) -> None:
    """Worker initializer: :func:`_die_with` the campaign process, then
    :func:`tune_worker_gc`."""
    _die_with(parent_pid)
    tune_worker_gc()


class Backend(ABC):
    """Executes tasks and yields outcomes as they complete (in any order)."""

    name: str = "backend"
    workers: int = 1

    @abstractmethod
    def run(self, tasks: Sequence[Task]) -> Iterator[RunOutcome]:
        """Yield one outcome per task. Closing the iterator cancels pending tasks."""

    def close(self) -> None:  # noqa: B027 - optional hook; most backends hold nothing
        """Release workers."""

    def describe(self) -> str:
        return f"{self.name} ({self.workers} worker{'s' if self.workers != 1 else ''})"


class SerialBackend(Backend):
    """Runs in the calling process, one after another (for debugging and tiny campaigns)."""

    name = "serial"

    def run(self, tasks: Sequence[Task]) -> Iterator[RunOutcome]:
        for run_id, run_json, record in tasks:
            yield execute_run(run_json, run_id, record)


#: Modules the forkserver imports once, before it forks any worker: the default run
#: function's simulator (SciPy's statistics alone take about 1 s to import), so a worker,
#: also one of a second pool of the same command, starts with them loaded.
FORKSERVER_PRELOAD = ("ugvnet.experiments.backends", "ugvnet.netsim.simulation")


def _start_context() -> multiprocessing.context.BaseContext:
    """``forkserver`` (preloading :data:`FORKSERVER_PRELOAD`) where the platform has it,
    else ``spawn``; see :class:`ProcessPoolBackend`."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    # takes effect when this process starts its forkserver (the first pool of the command)
    context.set_forkserver_preload(list(FORKSERVER_PRELOAD))
    return context


def _is_main_guard(statement: ast.stmt) -> bool:
    """Whether ``statement`` is ``if __name__ == "__main__":`` (either operand order)."""
    if not isinstance(statement, ast.If) or not isinstance(statement.test, ast.Compare):
        return False
    test = statement.test
    if len(test.ops) != 1 or not isinstance(test.ops[0], ast.Eq):
        return False
    operands = [test.left, *test.comparators]
    names = [o.id for o in operands if isinstance(o, ast.Name)]
    texts = [o.value for o in operands if isinstance(o, ast.Constant)]
    return names == ["__name__"] and texts == ["__main__"]


def unguarded_main_line() -> tuple[str, int] | None:
    """``(path, line)`` of the main script's top-level statement now running, unless that
    statement is ``if __name__ == "__main__":`` or no script file is running (an
    interactive session, a notebook cell, ``python -m package``).

    The ``forkserver`` and ``spawn`` start methods re-import the main script in every new
    worker. Top-level code that starts a pool outside that guard would run again in each
    worker, which then dies while starting (the pool breaks with ``BrokenProcessPool``), so
    :func:`worker_pool` refuses it before starting any worker.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    module_name = getattr(getattr(main, "__spec__", None), "name", "")
    if path is None or module_name == "__main__" or module_name.endswith(".__main__"):
        return None  # an interactive session, or a package's __main__ (never re-imported)
    frame: types.FrameType | None = sys._getframe(1)
    script_line = None
    while frame is not None:
        code = frame.f_code
        if code.co_name == "<module>" and frame.f_globals.get("__name__") == "__main__":
            if os.path.abspath(code.co_filename) == os.path.abspath(path):
                script_line = frame.f_lineno
        frame = frame.f_back
    if script_line is None:
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=path)
    except (OSError, SyntaxError, ValueError):
        return None  # the script cannot be read back: leave the decision to the pool
    for statement in tree.body:
        end = statement.end_lineno or statement.lineno
        if statement.lineno <= script_line <= end:
            return None if _is_main_guard(statement) else (path, statement.lineno)
    return None


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes as :class:`ProcessPoolBackend` uses: started by the
    ``forkserver`` (or ``spawn``), dying with this process and leaving Ctrl-C to it. Stop
    it with :func:`stop_pool`.

    Raises :class:`InputError` when called from a script's top-level code outside
    ``if __name__ == "__main__":`` (:func:`unguarded_main_line`).
    """
    unguarded = unguarded_main_line()
    if unguarded is not None:
        path, line = unguarded
        raise InputError(
            "script",
            f"{path}, line {line}",
            "worker processes started from a script's top-level code under "
            'if __name__ == "__main__": (each worker re-imports the script; '
            "docs/experiments.md)",
        )
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=_start_context(),
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )


def stop_pool(pool: ProcessPoolExecutor, finished: bool) -> None:
    """Shut ``pool`` down; unless every task ``finished``, kill its workers first.

    Interrupted (Ctrl-C or the caller stopped early): runs in progress are abandoned, not
    awaited, so the command stops at once; their results were never stored and a resume
    runs them again. The pool then fails every pending future itself (cancelling them first
    would make its manager thread print an InvalidStateError traceback on Python 3.11).
    """
    if not finished:
        for process in list(getattr(pool, "_processes", {}).values()):
            process.kill()
    pool.shutdown(wait=True)


class ProcessPoolBackend(Backend):
    """A local :class:`ProcessPoolExecutor` with the ``forkserver`` (or ``spawn``) context.

    Fork is avoided: the parent may hold threads (rich's progress refresher, Dask) and a
    SQLite connection that must not be duplicated into workers.
    """

    name = "process pool"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1

    def run(self, tasks: Sequence[Task]) -> Iterator[RunOutcome]:
        if not tasks:
            return
        pool = worker_pool(self.workers)
        pending: set[Future[RunOutcome]] = set()
        finished = False
        try:
            # Keep a bounded window in flight so Ctrl-C leaves little work to cancel.
            queue = list(tasks)[::-1]
            window = 4 * self.workers
            while queue or pending:
                while queue and len(pending) < window:
                    run_id, run_json, record = queue.pop()
                    pending.add(pool.submit(execute_run, run_json, run_id, record))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
            finished = True
        finally:
            stop_pool(pool, finished)


#: Most local worker processes per core (``--jobs``, ``--dask local:N``): more only adds
#: overhead, and a mistyped count must not start thousands of processes.
MAX_JOBS_PER_CORE = 8


def max_local_workers() -> int:
    """The most worker processes this machine accepts (:data:`MAX_JOBS_PER_CORE` per core)."""
    return MAX_JOBS_PER_CORE * (os.cpu_count() or 1)


def check_dask_address(address: str) -> int | None:
    """Check the form of a ``--dask`` address before any work: ``local:N`` gives N (the
    LocalCluster's workers, at most :func:`max_local_workers`), a scheduler address
    (``tcp://host:port``) None; anything else is an :class:`InputError`. Whether a
    scheduler answers is only known on connecting."""
    if address.startswith("local:"):
        count = address.removeprefix("local:")
        limit = max_local_workers()
        if not count.isdigit() or not 1 <= int(count) <= limit:
            raise InputError(
                "dask",
                address,
                f"local:N with N from 1 to {limit} ({MAX_JOBS_PER_CORE} per core), "
                "or tcp://host:port",
            )
        return int(count)
    if "://" not in address:
        raise InputError("dask", address, "tcp://host:port or local:N")
    return None


class DaskBackend(Backend):
    """Dask distributed: ``tcp://host:8786`` connects to a scheduler, ``local:N`` starts a
    LocalCluster with N single-threaded worker processes (needs ``ugvnet[dask]``)."""

    name = "dask"

    def __init__(self, address: str, processes: bool = True) -> None:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise InputError(
                "dask", address, "an installed Dask (`pip install ugvnet[dask]`)"
            ) from None
        self._cluster = None
        local_workers = check_dask_address(address)
        if local_workers is not None:
            self.workers = local_workers
            # Worker processes inherit an ignored SIGINT: Ctrl-C is the parent's to handle
            # (it cancels the runs and closes the cluster), so no worker prints a traceback.
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=processes,
                    dashboard_address=None,
                    silence_logs=40,
                )
            finally:
                signal.signal(signal.SIGINT, previous)
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(address, timeout=10)
            except OSError as exc:
                raise InputError("dask", address, f"a reachable Dask scheduler ({exc})") from None
            self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))
        self.address = address
        # runs on every worker connected now and on every one that joins later
        self._client.register_worker_callbacks(setup=tune_worker_gc)

    def run(self, tasks: Sequence[Task]) -> Iterator[RunOutcome]:
        from dask.distributed import as_completed

        if not tasks:
            return
        futures = [
            self._client.submit(
                execute_run, run_json, run_id, record, key=f"ugvnet-run-{run_id}", pure=False
            )
            for run_id, run_json, record in tasks
        ]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            self._client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_backend(jobs: int | None = None, dask: str | None = None) -> Backend:
    """The backend the CLI options ask for: Dask if ``dask`` is given, serial for
    ``jobs == 1``, otherwise a process pool with ``jobs`` (default: all cores) workers."""
    if dask:
        return DaskBackend(dask)
    if jobs is not None and jobs < 1:
        raise InputError("jobs", jobs, "an integer >= 1")
    if jobs == 1:
        return SerialBackend()
    return ProcessPoolBackend(jobs)
