"""Clocks. The simulation itself counts ticks; these tell the endpoint when to step and send.

- ``WallClock``: the only place that reads time.monotonic; ``sim_s`` runs at ``speed`` x wall time.
- ``ManualClock``: a clock tests advance by hand (deterministic).
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """Wall time (for idle heartbeats and timeouts) and the target simulated time (real-time mode)."""

    def wall_s(self) -> float:
        """Seconds of wall time since the clock started."""
        ...

    def sim_s(self) -> float:
        """Simulated seconds the vehicle should have reached (wall time x speed)."""
        ...


class WallClock:
    """Monotonic wall clock with a speed factor for real-time mode."""

    def __init__(self, speed: float = 1.0) -> None:
        if not speed > 0.0:
            raise ValueError(f"speed {speed!r} must be > 0")
        self.speed = speed
        self._t0 = time.monotonic()

    def wall_s(self) -> float:
        """Seconds since start."""
        return time.monotonic() - self._t0

    def sim_s(self) -> float:
        """Speed-scaled seconds since start."""
        return (time.monotonic() - self._t0) * self.speed


class ManualClock:
    """A clock advanced by ``advance``; for tests."""

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed
        self.t = 0.0

    def advance(self, dt_s: float) -> None:
        """Move wall time forward by dt_s."""
        self.t += dt_s

    def wall_s(self) -> float:
        """Wall seconds."""
        return self.t

    def sim_s(self) -> float:
        """Speed-scaled seconds."""
        return self.t * self.speed
