"""Every setpoint the vehicle receives, with the system's monotonic clock, as CSV (evaluation only).

``firmware-sim --setpoint-log PATH`` wraps the vehicle's ``submit_setpoint`` so that each setpoint is
written before the commander's rules apply to it:

    t_mono_s, roll_deg, pitch_deg, yaw_rate_deg_s, thrust16

``t_mono_s`` is ``time.monotonic()`` (CLOCK_MONOTONIC on Linux: one clock for every process on the
machine), so a ground station or a benchmark on the same machine can match its own send times to the
moment the vehicle applied each setpoint (tests/benchmarks/bench_radio.py). Not used by control.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from protocols.setpoint import FirmwareSetpoint

HEADER = "t_mono_s,roll_deg,pitch_deg,yaw_rate_deg_s,thrust16"


class SetpointLog:
    """Append-only CSV; rows are flushed once a second by ``flush_due`` and at ``close``."""

    def __init__(self, path: str | Path, now: Callable[[], float] = time.monotonic) -> None:
        self._f: TextIO = open(path, "w", encoding="ascii", buffering=1 << 16)  # noqa: SIM115
        self._f.write(HEADER + "\n")
        self.now = now
        self.rows = 0
        self._last_flush = now()

    def write(self, sp: FirmwareSetpoint) -> None:
        """One row, stamped now."""
        t = self.now()
        self._f.write(f"{t:.6f},{sp.roll_deg:.6g},{sp.pitch_deg:.6g},{sp.yaw_rate_deg_s:.6g},{sp.thrust16}\n")
        self.rows += 1
        if t - self._last_flush > 1.0:
            self._f.flush()
            self._last_flush = t

    def wrap(self, submit: Callable[[FirmwareSetpoint], None]) -> Callable[[FirmwareSetpoint], None]:
        """``submit`` with every setpoint logged first."""

        def logged(sp: FirmwareSetpoint) -> None:
            self.write(sp)
            submit(sp)

        return logged

    def close(self) -> None:
        """Flush and close."""
        if not self._f.closed:
            self._f.close()
