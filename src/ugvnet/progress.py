"""Progress of long commands: a spinner in a terminal, timestamped lines otherwise.

A command that may work for more than a few seconds wraps the work in :class:`Heartbeat`
with a function that describes where it is (``"simulated 42.0 of 200 s"``). A daemon thread
reads that description: in a terminal it drives a rich status line on stderr; when stderr is
a file or a pipe it writes one plain line ``HH:MM:SS ugvnet <what>: <status>`` every
:data:`DEFAULT_INTERVAL_S` seconds (set ``UGVNET_PROGRESS_INTERVAL_S`` to change it), so a
log shows the command is alive. The first line comes after :data:`FIRST_LINE_S` (work
shorter than that prints nothing), the next ones at fixed times after it (a late line does
not delay the next), and the interval is below the 10 s we promise so that a busy machine
that wakes the thread late still gets a line at least every 10 s. The thread only reads;
the work is never slowed or changed.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType

#: Seconds between plain progress lines when stderr is not a terminal (the promise is a line
#: at least every 10 s; 2 s are left for a thread woken late on a loaded machine).
DEFAULT_INTERVAL_S = 8.0
INTERVAL_ENV = "UGVNET_PROGRESS_INTERVAL_S"
#: Seconds before the first plain line (or the interval, if shorter): the process start
#: and imports have already passed before the work begins.
FIRST_LINE_S = 2.0


def interval_s() -> float:
    """The plain-line interval: ``UGVNET_PROGRESS_INTERVAL_S`` if set to a positive number."""
    try:
        value = float(os.environ.get(INTERVAL_ENV, DEFAULT_INTERVAL_S))
    except ValueError:
        return DEFAULT_INTERVAL_S
    return value if 0 < value < float("inf") else DEFAULT_INTERVAL_S


class Heartbeat:
    """Context manager reporting ``status()`` while the block runs (see the module doc)."""

    def __init__(self, what: str, status: Callable[[], str]) -> None:
        self.what = what
        self.status = status
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._terminal = sys.stderr.isatty()

    def _describe(self) -> str:
        try:
            return self.status()
        except Exception as exc:  # noqa: BLE001 - a status read mid-update must not kill work
            return f"(status unavailable: {type(exc).__name__})"

    def _plain(self) -> None:
        period = interval_s()
        started = time.monotonic()
        due = started + min(period, FIRST_LINE_S)
        while not self._stop.wait(max(0.0, due - time.monotonic())):
            now = time.monotonic()
            due += period * max(1, math.ceil((now - due) / period))  # skip beats missed
            elapsed = now - started
            sys.stderr.write(
                f"{time.strftime('%H:%M:%S')} ugvnet {self.what}: {self._describe()} "
                f"({elapsed:.0f} s elapsed)\n"
            )
            sys.stderr.flush()

    def _spinner(self) -> None:
        from rich.console import Console

        console = Console(stderr=True)
        with console.status(f"{self.what} ...") as status:
            while not self._stop.wait(0.5):
                status.update(f"{self.what}: {self._describe()}")

    def __enter__(self) -> Heartbeat:
        target = self._spinner if self._terminal else self._plain
        self._thread = threading.Thread(target=target, name="ugvnet-progress", daemon=True)
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
