"""Soak fuzzing: >= 10 000 cases per target, each under a 10 s / 2 GB guard.

Usage::

    PYTHONPATH=src python benchmarks/fuzz.py                 # every target, 10 000 cases
    PYTHONPATH=src python benchmarks/fuzz.py --cases 500 --targets aodv_codec toml_text

Each target runs in its own process with its address space limited to 2 GB
(``RLIMIT_AS``) and an alarm of 10 s per case. A case that raises anything but the
documented input error (which the target already swallows), runs past 10 s or exhausts the
memory counts as a failure; the first failures are printed with their input. Prints one row
per target: cases, failures, slowest case (s), peak RSS (MB).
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

CASE_LIMIT_S = 10
MEMORY_LIMIT_BYTES = 2 * 1024**3


class CaseTimeout(BaseException):
    """A case ran past :data:`CASE_LIMIT_S`."""


def _targets():
    from hypothesis import strategies as st
    from tests.fuzz import targets as t

    return {
        "cli_args": (t.cli_args(), t.run_cli),
        "simulation_pipeline": (t.mutated(t.VALID_SIMULATION), t.check_simulation_config),
        "tracking_config": (t.mutated(t.VALID_TRACKING), t.check_tracking_config),
        "campaign_config": (t.mutated(t.VALID_CAMPAIGN), t.check_campaign_config),
        "toml_text": (st.text(alphabet="[]{}=.\"'ab1 \n#", max_size=200), t.check_toml_text),
        "aodv_codec": (st.binary(max_size=64), t.check_aodv_bytes),
        "ns2_reader": (None, None),  # the property test of tests/fuzz/test_fuzz_ns2.py
    }


def _run_target(name: str, cases: int, queue) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    os.chdir(tempfile.mkdtemp(prefix=f"ugvnet-fuzz-{name}-"))  # outputs a case names go here

    def on_alarm(*_):
        raise CaseTimeout

    signal.signal(signal.SIGALRM, on_alarm)
    from hypothesis import HealthCheck, given, settings

    stats = {"target": name, "cases": 0, "failures": 0, "slowest_s": 0.0, "examples": []}
    if name == "ns2_reader":
        from tests.fuzz import test_fuzz_ns2 as ns2

        inner = ns2.test_positions_equal_the_reference_interpreter.hypothesis.inner_test
        strategy_args = ns2.test_positions_equal_the_reference_interpreter.hypothesis
        del strategy_args
        from hypothesis import strategies as st

        strategy = st.tuples(ns2.traces(), st.lists(st.floats(0.0, 1.0), max_size=6))

        def check(case):
            inner(*case)
    else:
        strategy, check = _targets()[name]

    @settings(
        max_examples=cases,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=strategy)
    def body(case) -> None:
        stats["cases"] += 1
        start = time.perf_counter()
        signal.alarm(CASE_LIMIT_S)
        try:
            check(case)
        except (Exception, CaseTimeout, MemoryError, RecursionError) as exc:
            stats["failures"] += 1
            if len(stats["examples"]) < 3:
                stats["examples"].append(
                    f"{type(exc).__name__}: {exc!s:.200} <- {case!r:.300}\n"
                    + "".join(traceback.format_exception(exc)[-3:])
                )
        finally:
            signal.alarm(0)
            stats["slowest_s"] = max(stats["slowest_s"], time.perf_counter() - start)

    body()
    stats["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put(stats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--targets", nargs="*", default=None)
    args = parser.parse_args()
    names = args.targets or list(_targets())
    ctx = multiprocessing.get_context("spawn")
    rows = []
    for name in names:
        queue = ctx.Queue()
        proc = ctx.Process(target=_run_target, args=(name, args.cases, queue))
        started = time.perf_counter()
        proc.start()
        proc.join()
        stats = queue.get() if not queue.empty() else {"target": name, "crashed": proc.exitcode}
        stats["wall_s"] = round(time.perf_counter() - started, 1)
        rows.append(stats)
        print(json.dumps({k: v for k, v in stats.items() if k != "examples"}), flush=True)
        for example in stats.get("examples", []):
            print("  " + example.replace("\n", "\n  "), flush=True)
    failed = sum(r.get("failures", 1) for r in rows)
    print(f"total: {sum(r.get('cases', 0) for r in rows)} cases, {failed} failures")
    raise SystemExit(1 if failed else 0)


if __name__ == "__main__":
    main()
