"""Soak fuzzing: >= 10 000 cases per target, each under a 10 s / 2 GB guard.

Usage::

    PYTHONPATH=src nice -n 10 python benchmarks/fuzz.py              # every target, 10 000
    PYTHONPATH=src python benchmarks/fuzz.py --cases 500 --targets aodv_codec toml_text

The targets are those of ``tests/fuzz/`` (:mod:`tests.fuzz.targets`): CLI arguments, the
TOML file of every command run through the CLI, each configuration schema, TOML text, the
AODV codec, the ns-2 reader against its reference interpreter, and the simulator pipeline
on mutated valid configurations. CLI cases run in-process (``ugvnet.cli.app.main``) under
a small fuzzing work budget (:func:`tests.fuzz.targets.small_work`), so an accepted case
is a small run.

Each target runs in its own process with its address space limited to 2 GB
(``RLIMIT_AS``), a limit of 10 s of CPU per case and, against hangs, 120 s of wall time
(the machine may be shared). A case that raises anything but the documented input error
(which the target already swallows), runs past a limit or exhausts the memory counts as a
failure; the first failures are printed with their input. Before the timed cases, a few
valid ones run untimed so that lazy imports are not charged to the first case. Each case's
wall and CPU time are measured, and its peak resident memory too: the kernel's high-water mark
(``VmHWM``) is reset before the case (``/proc/self/clear_refs``) and read after it, so
the figure is the process's peak during that case (the interpreter and the imported
modules included). Prints one JSON row per target: cases, failures, timeouts, slowest case
(wall s), most CPU one case used (s), largest per-case peak RSS (MB), and the wall time of
the target; ``--json FILE`` also
writes the rows. Progress lines go to stderr every 10 s (:class:`ugvnet.progress.Heartbeat`).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests.fuzz.targets

#: CPU seconds one case may use (``ITIMER_PROF``): the machine is shared, so the limit is
#: on the work a case does, not on how long the scheduler keeps it waiting.
CASE_LIMIT_S = 10
#: Wall-clock seconds one case may take (``SIGALRM``): catches a case that hangs without
#: using the CPU (a sleep, a lock), with room for a loaded machine.
CASE_WALL_LIMIT_S = 120
MEMORY_LIMIT_BYTES = 2 * 1024**3

TARGETS = (
    "cli_args",
    "config_files",
    "simulation_pipeline",
    "tracking_config",
    "campaign_config",
    "node_config",
    "toml_text",
    "aodv_codec",
    "ns2_reader",
)


class CaseTimeout(BaseException):
    """A case ran past :data:`CASE_LIMIT_S` of CPU or :data:`CASE_WALL_LIMIT_S` of wall time."""


def _target(name: str):
    """(hypothesis strategy, check function) of target ``name``."""
    from hypothesis import strategies as st
    from tests.fuzz import targets as t

    if name == "ns2_reader":
        from tests.fuzz import test_fuzz_ns2 as ns2

        inner = ns2.test_positions_equal_the_reference_interpreter.hypothesis.inner_test
        strategy = st.tuples(ns2.traces(), st.lists(st.floats(0.0, 1.0), max_size=6))
        return strategy, lambda case: inner(*case)
    return {
        "cli_args": (t.cli_args(), t.run_cli),
        "config_files": (t.config_files(), t.check_config_file),
        "simulation_pipeline": (t.simulation_configs(), t.check_simulation_config),
        "tracking_config": (t.mutated(t.VALID_TRACKING), t.check_tracking_config),
        "campaign_config": (t.mutated(t.VALID_CAMPAIGN), t.check_campaign_config),
        "node_config": (t.mutated(t.VALID_NODE), t.check_node_config),
        "toml_text": (st.text(alphabet=t.TOML_CHARS, max_size=200), t.check_toml_text),
        "aodv_codec": (st.binary(max_size=64), t.check_aodv_bytes),
    }[name]


def _warm_up_cases(name: str) -> list:
    """Valid cases that import what the target's cases import (run untimed, uncounted)."""
    from tests.fuzz import targets as t

    return {
        "cli_args": [["simulate"], ["track"], ["campaign", "run", "quick"], ["view", "."]],
        "config_files": [(command, make()) for command, make in t.VALID_FILES.items()],
        "simulation_pipeline": [t.VALID_SIMULATION, t.VALID_SIMULATION_NS3],
        "tracking_config": [t.VALID_TRACKING],
        "campaign_config": [t.VALID_CAMPAIGN],
        "node_config": [t.VALID_NODE],
    }.get(name, [])


class PeakMemory:
    """Peak resident memory of this process between :meth:`reset` and :meth:`read_bytes`
    (Linux ``VmHWM``; without ``clear_refs`` it is the peak since the process started)."""

    def reset(self) -> None:
        try:
            with open("/proc/self/clear_refs", "w") as fh:
                fh.write("5")  # "5": reset the peak RSS to the current RSS
        except OSError:
            pass  # not Linux, or not allowed: read_bytes falls back to the lifetime peak

    def read_bytes(self) -> float:
        try:
            with open("/proc/self/status") as fh:
                for line in fh:
                    if line.startswith("VmHWM:"):
                        return float(line.split()[1]) * 1024.0
        except OSError:
            pass  # not Linux: getrusage below
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0


def _run_target(
    name: str, cases: int, queue, seed: int | None = None, partial: Path | None = None
) -> None:
    """Run target ``name`` for ``cases`` cases; put the stats on ``queue`` (and write them
    to ``partial`` every 25 cases, so a soak stopped early still shows its numbers)."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    from tests.fuzz import targets as t

    # outputs a case names go here (t.cli_args keeps them relative or harmless)
    os.chdir(t.case_folder(Path(tempfile.mkdtemp(prefix=f"ugvnet-fuzz-{name}-"))))

    def on_limit(signum, _frame):
        raise CaseTimeout(signal.Signals(signum).name)

    signal.signal(signal.SIGALRM, on_limit)
    signal.signal(signal.SIGPROF, on_limit)
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hypothesis_seed

    from ugvnet.progress import Heartbeat

    strategy, check = _target(name)
    for case in _warm_up_cases(name):
        check(case)
    peak = PeakMemory()
    stats = {
        "target": name,
        "cases": 0,
        "failures": 0,
        "timeouts": 0,
        "slowest_s": 0.0,
        "most_cpu_s": 0.0,
        "peak_rss_mb": 0.0,
        "examples": [],
    }

    @settings(
        max_examples=cases,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=strategy)
    def body(case) -> None:
        stats["cases"] += 1
        peak.reset()
        start, cpu_start = time.perf_counter(), time.process_time()
        signal.setitimer(signal.ITIMER_PROF, CASE_LIMIT_S)
        signal.alarm(CASE_WALL_LIMIT_S)
        try:
            check(case)
        except (Exception, CaseTimeout, MemoryError, RecursionError) as exc:
            stats["failures"] += 1
            stats["timeouts"] += isinstance(exc, CaseTimeout)
            if len(stats["examples"]) < 5:
                stats["examples"].append(
                    f"{type(exc).__name__}: {exc!s:.300} <- {case!r:.400}\n"
                    + "".join(traceback.format_exception(exc)[-4:])
                )
                print(f"fuzz {name} failure: {stats['examples'][-1]}", file=sys.stderr, flush=True)
        finally:
            signal.alarm(0)
            signal.setitimer(signal.ITIMER_PROF, 0)
            elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
            stats["slowest_s"] = round(max(stats["slowest_s"], elapsed), 3)
            stats["most_cpu_s"] = round(max(stats["most_cpu_s"], cpu), 3)
            stats["peak_rss_mb"] = round(max(stats["peak_rss_mb"], peak.read_bytes() / 1e6), 1)
            if partial is not None and stats["cases"] % 25 == 0:
                partial.write_text(json.dumps(stats) + "\n")

    if seed is not None:
        body = hypothesis_seed(seed)(body)
    with Heartbeat(
        f"fuzz {name}",
        lambda: f"{stats['cases']} of {cases} cases, {stats['failures']} failures",
    ):
        body()
    queue.put(stats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--targets", nargs="*", default=None, choices=TARGETS)
    parser.add_argument("--json", type=Path, default=None, help="Also write the rows here.")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="Hypothesis seed: the same seed generates the same cases (several processes "
        "with different seeds share a long soak).",
    )
    args = parser.parse_args()
    # one BLAS thread per target process: the fuzz cases are small, the machine shared
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    names = args.targets or list(TARGETS)
    ctx = multiprocessing.get_context("spawn")
    rows = []
    for name in names:
        partial = None
        if args.json is not None:
            partial = args.json.with_name(f"{args.json.stem}.{name}.partial.json")
        queue = ctx.Queue()
        proc = ctx.Process(target=_run_target, args=(name, args.cases, queue, args.seed, partial))
        started = time.perf_counter()
        proc.start()
        stats = None
        while stats is None:  # read before join: a large result would block the child's exit
            try:
                stats = queue.get(timeout=1.0)
            except Exception:  # noqa: BLE001 - queue.Empty: still running, or died
                if not proc.is_alive():
                    stats = {"target": name, "crashed": proc.exitcode}
        proc.join()
        if proc.exitcode:
            stats.setdefault("crashed", proc.exitcode)
        stats["wall_s"] = round(time.perf_counter() - started, 1)
        stats["seed"] = args.seed
        rows.append(stats)
        print(json.dumps({k: v for k, v in stats.items() if k != "examples"}), flush=True)
        for example in stats.get("examples", []):
            print("  " + example.replace("\n", "\n  "), flush=True)
        if args.json is not None:
            args.json.write_text(json.dumps(rows, indent=1) + "\n")
    failed = sum(r.get("failures", 1) + bool(r.get("crashed")) for r in rows)
    print(
        f"total: {sum(r.get('cases', 0) for r in rows)} cases, {failed} failures; "
        f"slowest case {max(r.get('slowest_s', 0) for r in rows):.2f} s wall, "
        f"{max(r.get('most_cpu_s', 0) for r in rows):.2f} s CPU, "
        f"largest per-case peak RSS {max(r.get('peak_rss_mb', 0) for r in rows):.0f} MB"
    )
    raise SystemExit(1 if failed else 0)


if __name__ == "__main__":
    main()
