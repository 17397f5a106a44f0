"""The flight's once-a-second record (summary.json, events.jsonl, links.jsonl while flying), written by a
thread of its own so the control loop never waits for the file system.

Why: the three atomic rewrites (write a temporary file, rename it over the old one) took 3-4 ms each on
this machine's disk, 10 ms together, and up to 17 ms under load; done on the loop's thread, the tick after a
checkpoint was late by that much: once a second per vehicle, which is the p99 of the real-time loop's
jitter, and 0.1-0.2 s of a lockstep flight's wall time.

What stays the same: the record is built on the loop's thread, right after the tick's setpoint was sent,
from the flight's state at that tick (the caller serialises it there, so nothing the loop changes later can
leak into it); a killed ground station still leaves the last checkpoint that reached the disk. If the
writer falls behind, a newer checkpoint replaces the one still waiting (counted in ``superseded``): only the
latest state is worth writing. ``close()`` writes what is pending and stops the thread; the flight calls it
before writing its final record, so a late checkpoint can never overwrite the final summary.

The writer's thread does file I/O only, no Python work to speak of: in a real-time fleet every vehicle's loop
shares this interpreter's lock with it, and a thread that encodes JSON for a millisecond delays whichever
loop's tick falls due meanwhile (gcs/runtime/fleet_realtime.py). So events.jsonl and links.jsonl, which only
grow, are appended to (``JsonLinesTail``): each checkpoint encodes only the lines new since the last one, on
the loop's thread (a few a second), instead of the writer re-encoding the whole file every second.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


class RecordWriter:
    """One background thread running the latest submitted write job."""

    def __init__(self, name: str = "gcs-record") -> None:
        self._cv = threading.Condition()
        self._job: Callable[[], None] | None = None
        self._closed = False
        self.written = 0  # jobs run
        self.superseded = 0  # jobs replaced by a newer one before they ran
        self.error: str | None = None  # the last write's failure (gcs fly prints it as a warning at the end)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        """Queue a write; a job still waiting is dropped for it (the newer state wins)."""
        with self._cv:
            if self._closed:
                raise RuntimeError("the record writer is closed")
            if self._job is not None:
                self.superseded += 1
            self._job = job
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._job is not None or self._closed)
                job, self._job = self._job, None
                if job is None:  # closed with nothing pending
                    return
            try:
                job()
            except OSError as exc:
                self.error = f"{type(exc).__name__}: {exc}"
            self.written += 1

    def close(self, timeout_s: float = 30.0) -> None:
        """Write what is pending, then stop the thread (idempotent)."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        self._thread.join(timeout_s)


class JsonLinesTail:
    """A JSON-lines file (one object a line) kept up to date while flying by appending the new lines only.

    ``take(items)`` (the loop's thread, at a checkpoint): encodes ``items`` past those taken before (the list
    only grows) and keeps the text pending. ``flush()`` (the writer's thread): writes what is pending; the
    first flush starts the file afresh, later ones append. A superseded checkpoint loses nothing: the pending
    text accumulates until a flush. The flight's final record rewrites the file whole (atomically)."""

    def __init__(self, path: Path, encode: Callable[[Any], str]) -> None:
        self.path = path
        self._encode = encode
        self._taken = 0
        self._pending: list[str] = []
        self._started = False
        self._lock = threading.Lock()

    def take(self, items: Sequence[Any]) -> None:
        new = items[self._taken:]
        self._taken += len(new)
        text = "".join(self._encode(x) + "\n" for x in new)
        with self._lock:
            self._pending.append(text)

    def flush(self) -> None:
        with self._lock:
            text, self._pending = "".join(self._pending), []
            mode = "a" if self._started else "w"
            self._started = True
        with self.path.open(mode) as f:
            f.write(text)
