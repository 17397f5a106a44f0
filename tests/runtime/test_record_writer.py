"""The record writer (gcs/runtime/record_writer.py): the latest checkpoint wins, close() writes what is
pending before it returns, a failing write is recorded and does not stop the thread."""

from __future__ import annotations

import json
import threading

import pytest

from gcs.runtime.record_writer import JsonLinesTail, RecordWriter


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


def test_a_json_lines_tail_appends_only_new_lines_and_a_superseded_checkpoint_loses_none(tmp_path):
    path = tmp_path / "events.jsonl"
    path.write_text('{"stale": "from before"}\n')  # the first flush starts the file afresh
    tail = JsonLinesTail(path, lambda x: json.dumps({"k": x}))
    items: list[int] = []
    tail.take(items)
    tail.flush()
    assert path.read_text() == ""  # the file exists from the first checkpoint on, even with nothing in it
    encoded: list[int] = []
    tail._encode = lambda x: (encoded.append(x), json.dumps({"k": x}))[1]
    for chunk in ([1, 2], [3], [], [4, 5, 6]):
        items += chunk
        tail.take(items)  # two takes without a flush between them: a checkpoint replaced before it ran
        if chunk != [3]:
            tail.flush()
    assert encoded == [1, 2, 3, 4, 5, 6]  # each item encoded once, however many checkpoints there were
    assert [json.loads(line)["k"] for line in path.read_text().splitlines()] == [1, 2, 3, 4, 5, 6]


def test_the_record_writer_thread_flushes_tails_taken_on_another_thread(tmp_path):
    tail = JsonLinesTail(tmp_path / "links.jsonl", str)
    w = RecordWriter()
    items: list[int] = []
    for k in range(200):
        items.append(k)
        tail.take(items)
        w.submit(tail.flush)  # most are superseded while one runs: the pending text still all arrives
    w.close()
    assert [int(x) for x in (tmp_path / "links.jsonl").read_text().split()] == list(range(200))
