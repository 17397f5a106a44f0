"""SIGTERM and SIGHUP end a `gcs` command the way Ctrl-C does, so every child and server it started is
stopped by the same `finally` blocks (a service manager's stop, a closed terminal, `kill PID`).

``ending_signals()`` turns SIGTERM / SIGHUP into ``Terminated`` (a KeyboardInterrupt: every path that
cleans up after Ctrl-C cleans up after these too). `gcs fly` goes further while it flies: the first
SIGINT, SIGTERM or SIGHUP asks the flight to land (gcs/runtime/fly.py ``sigint_flag``).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

ENDING_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; ``signum`` says which (exit code 128 + signum)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise(signum: int, _frame: object) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def ending_signals() -> Iterator[None]:
    """While inside: SIGTERM / SIGHUP raise Terminated in the main thread, and SIGINT raises KeyboardInterrupt
    even if this process was started with SIGINT ignored (handlers restored after).

    A shell starts a background job (``cmd &`` without job control, as in a script) with SIGINT ignored, and
    Python then leaves it ignored: `gcs router` started that way outlived a Ctrl-C sent to it. `gcs fly` set
    its own SIGINT handler already; every command now ends on SIGINT the same way, however it was started."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise) for s in ENDING_SIGNALS}
    old[signal.SIGINT] = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
