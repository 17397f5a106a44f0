"""One lockstep clock for a fleet: every vehicle's runner sees its own view, and no view moves past the
slowest vehicle still flying.

In lockstep a single runner's time is its vehicle's time: ``sleep_until(t)`` is called with the
time stamp of the telemetry that answered the last setpoint (gcs/runtime/flight.py, ``_wait_tick``).
A fleet of runners (one thread each, gcs/runtime/fleet_fly.py) shares one FleetClock: a view's
``sleep_until(t)`` records that its vehicle has been stepped to t, then waits until every vehicle
still in the fleet has been stepped at least to t. So no runner sends the setpoint of the next step
before every emulator has answered this one: the fleet clock advances only when every vehicle has
been stepped. A vehicle that is done (its runner returned, or failed) leaves the fleet and no
longer holds the others back.

A view's ``now()`` is its own vehicle's time, exactly what a LockstepClock would say: the one-element
fleet flies tick for tick like the single flight.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable


class FleetClock:
    """Simulated fleet time: the least vehicle time over the vehicles still in the fleet."""

    def __init__(self, ids: Iterable[str], start_s: float = 0.0) -> None:
        self._t = dict.fromkeys(ids, start_s)
        if not self._t:
            raise ValueError("a fleet clock needs at least one vehicle")
        self._active = set(self._t)
        self._cv = threading.Condition()
        self.waits = 0  # sleep_until calls that had to wait for another vehicle (a lockstep figure)

    def view(self, vid: str) -> VehicleClock:
        if vid not in self._t:
            raise KeyError(f"vehicle {vid!r} is not in this fleet clock")
        return VehicleClock(self, vid)

    def fleet_now(self) -> float:
        """The fleet's time: the least time of the vehicles still flying (the last time once all left)."""
        with self._cv:
            return self._floor()

    def _floor(self) -> float:
        return min((self._t[v] for v in self._active), default=max(self._t.values()))

    def _advance(self, vid: str, t_s: float) -> None:
        with self._cv:
            self._t[vid] = max(self._t[vid], t_s)
            self._cv.notify_all()
            if vid in self._active and self._floor() < self._t[vid] - 1e-12:
                self.waits += 1
                self._cv.wait_for(lambda: vid not in self._active or self._floor() >= self._t[vid] - 1e-12)

    def leave(self, vid: str) -> None:
        """This vehicle is done: the others no longer wait for it."""
        with self._cv:
            self._active.discard(vid)
            self._cv.notify_all()

    def now_of(self, vid: str) -> float:
        with self._cv:
            return self._t[vid]


class VehicleClock:
    """One vehicle's view of a FleetClock (the Clock protocol of gcs/runtime/clock.py)."""

    def __init__(self, fleet: FleetClock, vid: str) -> None:
        self._fleet = fleet
        self.vid = vid

    def now(self) -> float:
        return self._fleet.now_of(self.vid)

    def advance_to(self, t_s: float) -> None:
        self._fleet._advance(self.vid, t_s)

    def sleep_until(self, deadline_s: float) -> None:
        self._fleet._advance(self.vid, deadline_s)
