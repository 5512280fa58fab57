"""Progress in non-terminal output: timestamped stderr lines at the configured interval
(forced to 1 s here through UGVNET_PROGRESS_INTERVAL_S, except for the 1000-node simulate,
which checks the default: a line at least every 10 s)."""

from __future__ import annotations

import datetime as dt
import os
import re
import subprocess
import sys

import pytest

LINE = re.compile(r"^(\d\d):(\d\d):(\d\d) ugvnet (\S+): (.*)$")


def progress_lines(*args: str) -> list[tuple[dt.datetime, str, str]]:
    env = {**os.environ, "UGVNET_PROGRESS_INTERVAL_S": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "ugvnet.cli.app", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = []
    for line in proc.stderr.splitlines():
        m = LINE.match(line)
        if m:
            h, mi, s = (int(m[i]) for i in (1, 2, 3))
            out.append((dt.datetime(2000, 1, 1, h, mi, s), m[4], m[5]))
    return out


def assert_regular(lines, what: str) -> None:
    assert len(lines) >= 2, lines
    assert all(name == what for _, name, _ in lines)
    gaps = [(b[0] - a[0]).total_seconds() % 86400 for a, b in zip(lines, lines[1:], strict=False)]
    assert max(gaps) <= 3, gaps  # every 1 s, give or take a loaded machine


@pytest.mark.slow
def test_simulate_reports_simulated_time(tmp_path) -> None:
    lines = progress_lines("simulate", "-n", "200", "-d", "200", "--json")
    assert_regular(lines, "simulate")
    assert any(re.match(r"simulated [\d.]+ of 200 s", text) for _, _, text in lines)


@pytest.mark.slow
def test_track_with_all_estimators_reports_each_phase(tmp_path) -> None:
    lines = progress_lines(
        "track", "--runs", "10", "--duration", "100", "--estimators", "ekf,ukf,pf,imm",
        "--particles", "100", "--out", str(tmp_path / "t"),
    )  # fmt: skip
    assert_regular(lines, "track")
    assert any("estimator" in text or "figures" in text for _, _, text in lines)


@pytest.mark.slow
def test_track_in_summary_mode_reports_the_chunks(tmp_path) -> None:
    lines = progress_lines(
        "track", "--runs", "2000", "--duration", "100", "--store", "summary", "--chunk", "50",
        "--out", str(tmp_path / "t"),
    )  # fmt: skip
    assert_regular(lines, "track")
    assert any(re.search(r"realizations \d+-\d+ of 2000", text) for _, _, text in lines), lines


def _cpu_s(pid: int) -> float:
    """CPU time (user + system, s) process ``pid`` has used so far (Linux /proc)."""
    with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime


def cpu_timed_stderr_lines(
    *args: str, env: dict[str, str]
) -> tuple[list[tuple[float, str]], float]:
    """Run the CLI with ``args`` in ``env``: each stderr line with the CPU time the command
    had used when it arrived, and the command's whole CPU time at its exit (s).

    CPU time, not the reader's clock: on a loaded machine the command gets a fraction of a
    core and its wall-clock gaps stretch with the load (12.5 s at load 8-12 on 2 cores), but
    a silent stretch of *work* shows in the CPU time whatever the load. The reader reads it
    when a line arrives, so a late reader can only make a gap look longer."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ugvnet.cli.app", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stderr is not None
    lines = [(_cpu_s(proc.pid), line.rstrip("\n")) for line in proc.stderr]
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.returncode == 0, lines[-5:]
    return lines, usage.ru_utime + usage.ru_stime


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="reads CPU times in /proc")
def test_thousand_node_simulate_shows_progress_at_least_every_10_s() -> None:
    # the default interval (no UGVNET_PROGRESS_INTERVAL_S); about 20 s of CPU. A line at
    # least every 10 s of the command's own work, from its start to its end: between two
    # lines, and from the last line to the exit (a silent phase after the simulation would
    # show there). The heartbeat's schedule is wall-clock (8 s), and a process never uses
    # more CPU than wall time (one busy thread), so an idle machine gives gaps of at most 8 s.
    env = {k: v for k, v in os.environ.items() if k != "UGVNET_PROGRESS_INTERVAL_S"}
    lines, total_cpu_s = cpu_timed_stderr_lines(
        "simulate", "-n", "1000", "-d", "60", "--json", env=env
    )
    progress = [(t, text) for t, text in lines if LINE.match(text)]
    assert len(progress) >= 2, lines
    assert all(LINE.match(text)[4] == "simulate" for _, text in progress)
    arrivals = [t for t, _ in progress] + [total_cpu_s]
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:], strict=False)]
    assert max(gaps) <= 10.0, gaps
    # the first line's own elapsed time counts from the start of the work (the process
    # start and imports before it are not the command's work: seconds on a loaded machine)
    assert int(re.search(r"\((\d+) s elapsed\)$", progress[0][1])[1]) <= 10, progress[0]
    assert any(re.search(r"simulated [\d.]+ of 60 s", text) for _, text in progress)
