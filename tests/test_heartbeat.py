"""The plain progress lines of :class:`ugvnet.progress.Heartbeat`: due at fixed times after
the start, so a slow status read or a late wake-up does not push every later line back."""

from __future__ import annotations

import io
import time
from contextlib import redirect_stderr

from ugvnet.progress import Heartbeat, interval_s


def test_lines_keep_their_schedule_when_the_status_is_slow(monkeypatch) -> None:
    monkeypatch.setenv("UGVNET_PROGRESS_INTERVAL_S", "0.2")
    calls: list[float] = []

    def slow_status() -> str:
        calls.append(time.monotonic())
        time.sleep(0.1)  # half the interval: waiting a full interval after it would drift
        return f"step {len(calls)}"

    err = io.StringIO()
    with redirect_stderr(err):
        started = time.monotonic()
        with Heartbeat("work", slow_status):
            time.sleep(2.1)
    lines = err.getvalue().splitlines()
    assert len(lines) == len(calls) >= 8  # 10 due; 8 leave room for a loaded machine
    assert all(" ugvnet work: step " in line for line in lines)
    # the k-th line is due at k x 0.2 s: with a 0.1 s status read the drifting schedule
    # (wait 0.2 s after each line) would put the 8th line at 8 x 0.3 = 2.4 s
    assert calls[7] - started < 8 * 0.2 + 0.25


def test_the_interval_setting_falls_back_to_the_default_when_it_is_not_positive(
    monkeypatch,
) -> None:
    from ugvnet.progress import DEFAULT_INTERVAL_S

    for bad in ("0", "-1", "nan", "inf", "soon"):
        monkeypatch.setenv("UGVNET_PROGRESS_INTERVAL_S", bad)
        assert interval_s() == DEFAULT_INTERVAL_S
    monkeypatch.setenv("UGVNET_PROGRESS_INTERVAL_S", "2.5")
    assert interval_s() == 2.5
    assert DEFAULT_INTERVAL_S < 10  # the promise: a line at least every 10 s
