"""Progress in non-terminal output: timestamped stderr lines at the configured interval
(forced to 1 s here through UGVNET_PROGRESS_INTERVAL_S, except for the 1000-node simulate,
which checks the default: a line at least every 10 s)."""

from __future__ import annotations

import datetime as dt
import os
import re
import subprocess
import sys
import time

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


def timed_stderr_lines(*args: str, env: dict[str, str]) -> list[tuple[float, str]]:
    """Run the CLI with ``args`` in ``env``: each stderr line with the time it arrived (s
    after launch, the reader's clock, not the line's own stamp)."""
    started = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "ugvnet.cli.app", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stderr is not None
    lines = [(time.monotonic() - started, line.rstrip("\n")) for line in proc.stderr]
    assert proc.wait(timeout=600) == 0, lines[-5:]
    return lines


@pytest.mark.slow
def test_thousand_node_simulate_shows_progress_at_least_every_10_s() -> None:
    # the default interval (no UGVNET_PROGRESS_INTERVAL_S); about 20 s of CPU
    env = {k: v for k, v in os.environ.items() if k != "UGVNET_PROGRESS_INTERVAL_S"}
    lines = timed_stderr_lines("simulate", "-n", "1000", "-d", "60", "--json", env=env)
    progress = [(t, text) for t, text in lines if LINE.match(text)]
    assert len(progress) >= 2, lines
    assert all(LINE.match(text)[4] == "simulate" for _, text in progress)
    arrivals = [t for t, _ in progress]
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:], strict=False)]
    assert max(gaps) <= 10.0, gaps
    # the first line's own elapsed time counts from the start of the work (the process
    # start and imports before it are not the command's work: seconds on a loaded machine)
    assert int(re.search(r"\((\d+) s elapsed\)$", progress[0][1])[1]) <= 10, progress[0]
    assert any(re.search(r"simulated [\d.]+ of 60 s", text) for _, text in progress)
