"""A bounded hand-off queue drained by one background thread: the loop's side never blocks.

The loop calls submit() (a lock-free-ish deque append, about a microsecond); when the queue is full
the item is dropped and counted (never a wait). The worker thread hands items to a handler that may
block (Zenoh BLOCK congestion control, Rerun batching) without slowing the loop.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class SinkStats:
    """Counters of one background sink."""

    submitted: int  # items offered by the loop
    handled: int  # items the handler processed
    dropped: int  # items refused because the queue was full
    errors: int  # items whose handler raised (logged once, never propagated to the loop)
    max_queue_depth: int
    last_error: str | None


class BackgroundWorker:
    """Runs handler(item) on a daemon thread for each submitted item, in order.

    blocking=True makes submit() wait for room instead of dropping (for replays, never for the loop).
    on_idle() (if given) is called by the worker about every idle_period_s when nothing arrives, and
    on_close() once after the last item (both on the worker thread).
    """

    def __init__(
        self,
        name: str,
        handler: Callable[[Any], None],
        *,
        maxsize: int = 8192,
        blocking: bool = False,
        on_idle: Callable[[], None] | None = None,
        on_close: Callable[[], None] | None = None,
        idle_period_s: float = 0.1,
    ) -> None:
        self._handler = handler
        self._on_idle = on_idle
        self._on_close = on_close
        self._idle = idle_period_s
        self._maxsize = maxsize
        self._blocking = blocking
        self._q: deque[Any] = deque()
        self._cv = threading.Condition(threading.Lock())
        self._closing = False
        self._submitted = self._handled = self._dropped = self._errors = self._max_depth = 0
        self._hook_errors = 0
        self._last_error: str | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item: object) -> bool:
        """Queue item for the worker; False (and counted) if the queue is full or closed."""
        self._submitted += 1
        q = self._q
        if self._closing:
            self._dropped += 1
            return False
        if len(q) >= self._maxsize:
            if not self._blocking:
                self._dropped += 1
                return False
            with self._cv:
                while len(q) >= self._maxsize and self._thread.is_alive():
                    self._cv.wait(0.05)
        q.append(item)
        depth = len(q)
        self._max_depth = max(self._max_depth, depth)
        if depth == 1:  # the worker may be waiting: wake it (cheap when nobody waits)
            with self._cv:
                self._cv.notify()
        return True

    def _run(self) -> None:
        q = self._q
        while True:
            if not q:
                with self._cv:
                    if not q and not self._closing:
                        self._cv.wait(self._idle)
                if not q:
                    if self._closing:
                        break
                    self._call(self._on_idle)
                    continue
            item = q.popleft()
            if self._blocking:
                with self._cv:
                    self._cv.notify_all()
            try:
                self._handler(item)
                self._handled += 1
            except Exception as exc:  # a sink must never take the loop down
                self._errors += 1
                self._last_error = f"{type(exc).__name__}: {exc}"
        self._call(self._on_close)

    def _call(self, fn: Callable[[], None] | None) -> None:
        if fn is None:
            return
        try:
            fn()
        except Exception as exc:
            self._hook_errors += 1
            self._last_error = f"{type(exc).__name__}: {exc}"

    def close(self, timeout_s: float = 10.0) -> bool:
        """Stop accepting items, drain the queue, run on_close; True if the thread ended in time."""
        with self._cv:
            self._closing = True
            self._cv.notify_all()
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def wait_idle(self, timeout_s: float = 10.0) -> bool:
        """Wait until every submitted item has been handled (or dropped)."""
        deadline = time.monotonic() + timeout_s
        while self._handled + self._errors + self._dropped < self._submitted:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.002)
        return True

    def stats(self) -> SinkStats:
        """A snapshot of the counters."""
        return SinkStats(
            self._submitted, self._handled, self._dropped, self._errors + self._hook_errors, self._max_depth,
            self._last_error,
        )
