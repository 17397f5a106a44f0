"""Clocks for the fixed-rate loop: wall clock (real vehicle or real-time emulator) or lockstep.

The control path never reads time itself; it asks the injected Clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class Clock(Protocol):
    """Monotonic seconds and a way to wait for an absolute deadline."""

    def now(self) -> float:
        """Seconds on this clock (monotonic)."""
        ...

    def sleep_until(self, deadline_s: float) -> None:
        """Return at or just after deadline_s on this clock."""
        ...


def end_turn_of(clock: Clock) -> Callable[[], None]:
    """The clock's ``end_turn()``, or a no-op. A real-time fleet's clock (gcs/runtime/fleet_realtime.py) lets
    one vehicle's loop run at a time: a loop holds its turn from its deadline until it blocks (a wait for
    telemetry, its next sleep_until) or finishes, and calls this then. A loop alone in its interpreter (every
    other clock) has no turn to give up."""
    return getattr(clock, "end_turn", None) or (lambda: None)


class WallClock:
    """time.monotonic with absolute deadlines: sleep to within spin_s of the deadline, then spin."""

    def __init__(
        self,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        spin_s: float = 0.0005,
    ) -> None:
        self._monotonic = monotonic
        self._sleep = sleep
        self._spin_s = spin_s

    def now(self) -> float:
        return self._monotonic()

    def sleep_until(self, deadline_s: float) -> None:
        remaining = deadline_s - self._monotonic()
        if remaining > self._spin_s:
            self._sleep(remaining - self._spin_s)
        while self._monotonic() < deadline_s:
            pass


class LockstepClock:
    """Simulated time that moves only when the vehicle says so (its telemetry time stamps).

    sleep_until never waits: in lockstep the loop's pace is the vehicle's reply to each setpoint.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = start_s

    def now(self) -> float:
        return self._t

    def advance_to(self, t_s: float) -> None:
        """Move time forward to t_s (never backwards)."""
        self._t = max(self._t, t_s)

    def sleep_until(self, deadline_s: float) -> None:
        self.advance_to(deadline_s)


class Deadlines:
    """Absolute tick deadlines t_k = t0 + k / rate (no drift), with overrun and jitter bookkeeping."""

    def __init__(self, t0_s: float, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.t0_s = t0_s
        self.period_s = 1.0 / rate_hz
        self.k = 0
        self.overruns = 0

    def deadline(self, k: int | None = None) -> float:
        return self.t0_s + (self.k if k is None else k) * self.period_s

    def next(self, now_s: float) -> float:
        """Advance to the next tick; if the loop overran by whole periods, skip them (counted)."""
        self.k += 1
        late = now_s - self.deadline()
        if late > self.period_s:
            skipped = int(late // self.period_s)
            self.overruns += skipped
            self.k += skipped
        return self.deadline()
