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


def test_a_timer_not_yet_due_re_arms_where_due_says_without_waking_the_router() -> None:
    # SetTimer.due: the router promises to answer an expiry before due() by re-arming at
    # due(); the driver does so itself, at the same place in the order of same-time
    # entries as the router's own re-arm (the first test above, with the same script)
    expiry = {"a": 2.0}
    router, kernel = run(
        [SetTimer("a", 1.0, lambda: expiry["a"]), SetTimer("b", 2.0)],
        {("b", 1): [SetTimer("c", 2.0)]},
    )
    assert router.fired == [(2.0, "b"), (2.0, "a"), (2.0, "c")]  # not (1.0, "a")
    assert kernel.events_processed == 4  # the re-arm still ran as an event


def test_a_timer_whose_due_is_gone_or_past_goes_to_the_router() -> None:
    router, _ = run(
        [SetTimer("h", 1.0, lambda: None), SetTimer("i", 1.0, lambda: 0.5)],
        {("i", 1): [SetTimer("i", 3.0, lambda: 3.0)]},  # the router's own re-arm
    )
    assert router.fired == [(1.0, "h"), (1.0, "i"), (3.0, "i")]


def test_runs_with_hellos_are_the_same_when_every_expiry_goes_to_the_router(
    monkeypatch, tmp_path
) -> None:
    """The shortcut changes no result: a driver that hands every neighbour-expiry to the
    router (as a driver ignoring SetTimer.due does) gives the same metrics, pcap bytes
    and event count, while the router sees more expiries."""
    from ugvnet.netsim.config import config_from_dict
    from ugvnet.netsim.simulation import simulate
    from ugvnet.routing.aodv.router import AodvRouter

    from .pinning import pinned_digest

    expiries = []
    original = AodvRouter._neighbour_timer

    def counted(self, now, neighbour, key):
        expiries.append(now)
        return original(self, now, neighbour, key)

    monkeypatch.setattr(AodvRouter, "_neighbour_timer", counted)

    def run_once(name: str) -> tuple[str, int, int]:
        expiries.clear()
        pcap = tmp_path / f"{name}.pcap"
        cfg = config_from_dict(
            {
                "nodes": 30,
                "duration_s": 20.0,
                "seed": 11,
                "area": {"width_m": 1000.0, "height_m": 800.0},
                "protocol": {"name": "locpred"},
                "mobility": {"model": "rwp", "params": {"speed_mps": 20.0}},
                "traffic": {"pairs": 3},
                "outputs": {"pcap": str(pcap)},
            }
        )
        result = simulate(cfg)
        # (the digest covers the metrics, the event count among them, and the pcap bytes)
        return pinned_digest(result.metrics, pcap), result.metrics["events"], len(expiries)

    shortcut = run_once("shortcut")
    monkeypatch.setattr(NodeDriver, "_fire_when_due", lambda self, timer: self._fire(timer[0]))
    every_expiry = run_once("every")
    assert shortcut[:2] == every_expiry[:2]
    assert every_expiry[2] > 2 * shortcut[2] > 0
