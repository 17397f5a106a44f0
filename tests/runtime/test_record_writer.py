"""The record writer (gcs/runtime/record_writer.py): the latest checkpoint wins, close() writes what is
pending before it returns, a failing write is recorded and does not stop the thread."""

from __future__ import annotations

import threading

import pytest

from gcs.runtime.record_writer import RecordWriter


def _busy(w: RecordWriter, order: list[int]) -> threading.Event:
    """Give the writer a first job that holds its thread until the returned event is set."""
    started, release = threading.Event(), threading.Event()

    def first() -> None:
        started.set()
        release.wait(10)
        order.append(1)

    w.submit(first)
    assert started.wait(10)
    return release


def test_close_writes_the_pending_job_and_a_newer_job_replaces_a_waiting_one():
    order: list[int] = []
    w = RecordWriter("test-record")
    release = _busy(w, order)
    for k in range(2, 7):  # 2..5 wait in turn and are replaced; 6 is the one left
        w.submit(lambda k=k: order.append(k))
    release.set()
    w.close()
    assert order == [1, 6]
    assert (w.written, w.superseded, w.error) == (2, 4, None)
    w.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        w.submit(lambda: None)


def test_a_failing_write_is_recorded_and_the_next_one_still_runs(tmp_path):
    order: list[int] = []
    w = RecordWriter()
    w.submit(lambda: (tmp_path / "missing" / "summary.json").write_text("{}"))  # no such folder: OSError
    w.close()
    assert w.written == 1
    assert w.error is not None
    assert w.error.startswith("FileNotFoundError")
    w2 = RecordWriter()
    release = _busy(w2, order)
    release.set()
    w2.submit(lambda: order.append(2))
    w2.close()
    assert order == [1, 2]
    assert w2.written == 2


def test_the_first_job_runs_at_once_without_a_newer_one():
    w = RecordWriter()
    ran = threading.Event()
    w.submit(ran.set)
    assert ran.wait(10)
    w.close()
    assert (w.written, w.superseded) == (1, 0)
