"""The node driver's timers: a timer that re-arms itself (NodeDriver._fire's shortcut
through Kernel.reschedule) behaves as SetTimer does everywhere else."""

from __future__ import annotations

from ugvnet.netsim.kernel import Kernel
from ugvnet.netsim.node import NodeDriver
from ugvnet.routing.base import CancelTimer, SetTimer, TimerExpired


class ScriptedRouter:
    """Answers each timer expiry with the actions scripted for (key, how many times it
    has expired so far); records (time, key) of every expiry."""

    def __init__(self, start: list, script: dict) -> None:
        self.address = 0
        self._start = start
        self._script = script
        self.fired: list[tuple[float, str]] = []
        self._count: dict[str, int] = {}

    def start(self, now: float) -> list:
        return self._start

    def handle(self, now: float, event: object) -> list:
        assert isinstance(event, TimerExpired)
        n = self._count[event.key] = self._count.get(event.key, 0) + 1
        self.fired.append((now, event.key))
        return self._script.get((event.key, n), [])


def run(start: list, script: dict) -> tuple[ScriptedRouter, Kernel]:
    kernel = Kernel()
    router = ScriptedRouter(start, script)
    driver = NodeDriver(0, router, kernel, None, None, None, 10)  # type: ignore[arg-type]
    driver.start(0.0)
    kernel.run()
    assert driver.timers == {}  # every timer ran or was cancelled, none left behind
    return router, kernel


def test_a_re_armed_timer_runs_after_the_entries_already_due_then_and_before_later_ones() -> None:
    router, kernel = run(
        [SetTimer("a", 1.0), SetTimer("b", 2.0)],
        {
            ("a", 1): [SetTimer("a", 2.0)],  # re-arms itself: after b, set earlier for 2 s
            ("b", 1): [SetTimer("c", 2.0)],  # set after a's re-arm: after a
        },
    )
    assert router.fired == [(1.0, "a"), (2.0, "b"), (2.0, "a"), (2.0, "c")]
    assert kernel.events_processed == 4


def test_a_re_armed_timer_can_be_cancelled_and_replaced() -> None:
    router, _ = run(
        [SetTimer("d", 1.0), SetTimer("e", 1.5), SetTimer("f", 1.0)],
        {
            ("d", 1): [SetTimer("d", 3.0)],
            ("f", 1): [SetTimer("f", 2.5)],
            # at 1.5 s: d's re-armed entry is cancelled, f's is replaced by a later one
            ("e", 1): [CancelTimer("d"), SetTimer("f", 4.0)],
        },
    )
    assert router.fired == [(1.0, "d"), (1.0, "f"), (1.5, "e"), (4.0, "f")]


def test_a_re_arm_into_the_past_runs_at_once_as_any_late_timer() -> None:
    router, _ = run([SetTimer("g", 1.0)], {("g", 1): [SetTimer("g", 0.5)]})
    assert router.fired == [(1.0, "g"), (1.0, "g")]
