"""A real-time fleet flight has this machine to itself, across the suite's workers.

A real-time fleet's loops busy-wait a core for the whole flight (docs/fleet-flight.md, "One thread, a core
kept busy"), and its emulators need what is left. With the suite's other worker busy beside it, or another
real-time fleet, an emulator of a 2-core machine can go without the CPU for half a second: its vehicle's
telemetry goes stale and its failsafe lands it. That is the machine, not the code under test.

So every test holds a shared lock while it runs (tests/conftest.py, autouse), and a real-time fleet flight
takes it exclusively (``one_realtime_fleet()``): it waits for the test running on the other worker to end,
and the other worker starts no test until the flight is over. A second lock (the turnstile) gives the
exclusive request precedence, so a stream of ordinary tests cannot starve it. Both are flocks on files in
the temp directory, released by the kernel if a holder dies.

A test that flies a real-time fleet in its body carries ``@pytest.mark.realtime_fleet`` (it then holds no
shared lock, which it would otherwise wait on itself); one whose module fixture flies it takes
``one_realtime_fleet()`` in the fixture, which pytest sets up before any test's own lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

_DIR = Path(tempfile.gettempdir())
MACHINE = _DIR / f"flatgcs-tests-machine-{os.getuid()}.lock"
TURNSTILE = _DIR / f"flatgcs-tests-turnstile-{os.getuid()}.lock"


@contextlib.contextmanager
def _flocked(path: Path, how: int) -> Iterator[None]:
    """Hold an flock (fcntl.LOCK_EX or LOCK_SH) on path while inside."""
    with open(path, "a") as f:
        fcntl.flock(f, how)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def one_realtime_fleet() -> Iterator[None]:
    """The machine to this flight: every other worker's test ended, and no new one starts meanwhile."""
    with _flocked(TURNSTILE, fcntl.LOCK_EX), _flocked(MACHINE, fcntl.LOCK_EX):
        yield


@contextlib.contextmanager
def sharing_the_machine() -> Iterator[None]:
    """An ordinary test: runs beside other ordinary tests, never beside a real-time fleet flight."""
    with contextlib.ExitStack() as stack:
        with _flocked(TURNSTILE, fcntl.LOCK_EX):  # behind any real-time flight waiting for the machine
            stack.enter_context(_flocked(MACHINE, fcntl.LOCK_SH))
        yield
