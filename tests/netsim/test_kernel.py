import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ugvnet.netsim.kernel import Kernel


def test_equal_times_run_in_insertion_order() -> None:
    kernel = Kernel()
    seen: list[str] = []
    for name in ("a", "b", "c", "d"):
        kernel.schedule(1.0, seen.append, name)
    kernel.schedule(0.5, seen.append, "first")
    kernel.run()
    assert seen == ["first", "a", "b", "c", "d"]


def test_events_scheduled_during_run_at_now_run_after_pending_ties() -> None:
    kernel = Kernel()
    seen: list[str] = []

    def spawn(_: object) -> None:
        seen.append("spawn")
        kernel.schedule(kernel.now, seen.append, "child")

    kernel.schedule(1.0, spawn)
    kernel.schedule(1.0, seen.append, "sibling")
    kernel.run()
    assert seen == ["spawn", "sibling", "child"]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=5), min_size=1, max_size=40))
def test_order_is_time_then_insertion(times: list[int]) -> None:
    kernel = Kernel()
    seen: list[int] = []
    for i, t in enumerate(times):
        kernel.schedule(float(t), seen.append, i)
    kernel.run()
    assert seen == sorted(range(len(times)), key=lambda i: (times[i], i))
    assert kernel.events_processed == len(times)


def test_cancelled_entries_do_not_run_and_are_not_counted() -> None:
    kernel = Kernel()
    seen: list[int] = []
    entries = [kernel.schedule(float(i), seen.append, i) for i in range(5)]
    entries[1].cancel()
    entries[3].cancel()
    kernel.run()
    assert seen == [0, 2, 4]
    assert kernel.events_processed == 3


def test_run_stops_at_horizon_and_resumes() -> None:
    kernel = Kernel()
    seen: list[int] = []
    for t in (1, 2, 3):
        kernel.schedule(float(t), seen.append, t)
    kernel.run(until_s=2.5)
    assert seen == [1, 2]
    assert kernel.now == 2.5
    kernel.run()
    assert seen == [1, 2, 3]


def test_scheduling_in_the_past_is_refused() -> None:
    kernel = Kernel()
    kernel.schedule(1.0, lambda _: kernel.schedule(0.5, print))
    with pytest.raises(ValueError, match="before now"):
        kernel.run()


def test_a_handle_cancels_only_its_own_entry_and_cancelling_twice_is_harmless() -> None:
    kernel = Kernel()
    seen: list[int] = []
    first = kernel.schedule(1.0, seen.append, 1)
    second = kernel.schedule(1.0, seen.append, 2)
    assert (first.time_s, first.cancelled) == (1.0, False)
    first.cancel()
    first.cancel()
    assert first.cancelled and not second.cancelled
    kernel.run()
    assert seen == [2] and kernel.events_processed == 1
    second.cancel()  # after it ran: nothing to undo
    assert seen == [2]


def test_a_rescheduled_handle_runs_again_ordered_as_a_new_entry_scheduled_then() -> None:
    # A timer that re-arms itself at its own firing time through reschedule() must take
    # the place that a fresh schedule() at that moment would: after every entry already
    # waiting for the same instant, before the entries scheduled after it.
    kernel = Kernel()
    seen: list[str] = []
    handles = {}

    def rearm(name: str) -> None:
        seen.append(name)
        if seen.count(name) == 1:
            kernel.schedule(2.0, seen.append, "scheduled-before")
            assert kernel.reschedule(handles[name], 2.0) is handles[name]
            kernel.schedule(2.0, seen.append, "scheduled-after")

    kernel.schedule(2.0, seen.append, "waiting")
    handles["timer"] = kernel.schedule(1.0, rearm, "timer")
    kernel.run()
    assert seen == ["timer", "waiting", "scheduled-before", "timer", "scheduled-after"]
    assert kernel.events_processed == 5


def test_reschedule_refuses_the_past_and_cancelled_handles() -> None:
    kernel = Kernel()
    handle = kernel.schedule(1.0, lambda _: None)
    kernel.run()
    with pytest.raises(ValueError):
        kernel.reschedule(handle, 0.5)
    handle.cancel()
    with pytest.raises(ValueError):
        kernel.reschedule(handle, 2.0)
