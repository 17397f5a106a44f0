"""One real-time fleet flight at a time on this machine, across the suite's workers.

A real-time fleet's loops busy-wait a core for the whole flight (docs/fleet-flight.md, "One thread, a core
kept busy"), and its emulators need the rest. Two such flights at once on a 2-core machine starve each
other's emulators: a preflight then fails for lack of telemetry, which is the machine, not the code under
test. The suite's two workers therefore take this lock (an flock on a file in the temp directory, released
by the kernel if the holder dies) around every real-time fleet flight; the other worker keeps running
everything else meanwhile.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

LOCK = Path(tempfile.gettempdir()) / f"flatgcs-tests-realtime-fleet-{os.getuid()}.lock"


@contextlib.contextmanager
def one_realtime_fleet() -> Iterator[None]:
    with open(LOCK, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
