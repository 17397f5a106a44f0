"""The hand-off queue: order kept, a full queue drops and counts (never waits), handler errors contained."""

from __future__ import annotations

import threading

from gcs.runtime.sample import FlightEvent
from gcs.telemetry import NullSink, TelemetrySink
from gcs.telemetry.worker import BackgroundWorker


def test_items_are_handled_in_order():
    got = []
    w = BackgroundWorker("t", got.append, maxsize=100_000)
    for i in range(20_000):
        assert w.submit(i)
    assert w.wait_idle(10.0)
    assert w.close()
    assert got == list(range(20_000))
    s = w.stats()
    assert (s.submitted, s.handled, s.dropped, s.errors) == (20_000, 20_000, 0, 0)


def test_full_queue_drops_and_counts_without_waiting():
    gate = threading.Event()
    got = []

    def slow(x: int) -> None:
        gate.wait(10.0)
        got.append(x)

    w = BackgroundWorker("t", slow, maxsize=10)
    accepted = [w.submit(i) for i in range(100)]
    gate.set()
    assert w.close()
    s = w.stats()
    # the worker may have taken the first item before the queue filled: 10 or 11 accepted
    assert sum(accepted) in (10, 11)
    assert s.dropped == 100 - sum(accepted)
    assert got == [i for i, ok in enumerate(accepted) if ok]
    assert not w.submit(5)
    assert w.stats().dropped == s.dropped + 1


def test_blocking_mode_never_drops():
    got = []
    w = BackgroundWorker("t", got.append, maxsize=4, blocking=True)
    for i in range(5000):
        w.submit(i)
    assert w.close()
    assert got == list(range(5000))
    assert w.stats().dropped == 0


def test_handler_errors_are_counted_not_raised():
    def bad(x: int) -> None:
        if x % 3 == 0:
            raise RuntimeError(f"boom {x}")

    w = BackgroundWorker("t", bad)
    for i in range(9):
        w.submit(i)
    assert w.close()
    s = w.stats()
    assert (s.handled, s.errors) == (6, 3)
    assert s.last_error == "RuntimeError: boom 6"


def test_sinks_satisfy_the_protocol():
    from gcs.dashboard.recorder import RerunDashboard
    from gcs.telemetry.zenoh_pub import ZenohPublisher

    assert isinstance(NullSink(), TelemetrySink)
    for cls in (ZenohPublisher, RerunDashboard):
        for name in ("publish_tick", "publish_event", "publish_link", "close"):
            assert callable(getattr(cls, name))
    NullSink().publish_event(FlightEvent(0.0, "info", "x"))
