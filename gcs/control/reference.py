"""The reference the tracker follows for the whole flight: the plan, then the hover (section 5.3).

Before the plan starts: the first point at rest. During [t0, t_traj_end]: the plan. After it: hover
at the last waypoint with zero velocity and acceleration, until tf_s = t_traj_end + hover_s (and
beyond, if the caller keeps asking).
"""

from __future__ import annotations

import math
from typing import Protocol

from gcs.types import RefSample

_ZERO = (0.0, 0.0, 0.0)


class PlanLike(Protocol):
    """What FlightReference needs from a plan (gcs.planning's Plan satisfies it)."""

    t0_s: float
    tf_s: float

    def sample(self, t: float) -> RefSample:
        """Reference position, velocity and acceleration at time t [s]."""
        ...


class FlightReference:
    """Reference evaluator for the flight: plan on [t0, t_traj_end], hover at rest outside it."""

    __slots__ = ("_end", "_plan", "_sample", "_start", "hover_s", "t0_s", "t_traj_end_s", "tf_s")

    def __init__(self, plan: PlanLike, hover_s: float) -> None:
        t0 = float(plan.t0_s)
        t1 = float(plan.tf_s)
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
            raise ValueError(f"plan times must be finite with tf_s > t0_s, got t0_s={t0!r}, tf_s={t1!r}")
        if not (math.isfinite(hover_s) and hover_s >= 0.0):
            raise ValueError(f"hover_s = {hover_s!r} s must be a finite number >= 0")
        self._plan = plan
        self._sample = plan.sample
        self.t0_s = t0
        self.t_traj_end_s = t1
        self.hover_s = float(hover_s)
        self.tf_s = t1 + self.hover_s
        self._start = RefSample(p_W=tuple(plan.sample(t0).p_W), v_W=_ZERO, a_W=_ZERO)
        self._end = RefSample(p_W=tuple(plan.sample(t1).p_W), v_W=_ZERO, a_W=_ZERO)

    @property
    def plan(self) -> PlanLike:
        """The trajectory part of the flight."""
        return self._plan

    def sample(self, t: float) -> RefSample:
        """Reference at time t [s]: rest at the start, the plan, then hover at the last waypoint.

        Raises ValueError for a NaN time (a clock fault, not something to fly).
        """
        if t < self.t0_s:
            return self._start
        if t <= self.t_traj_end_s:
            return self._sample(t)
        if t > self.t_traj_end_s:
            return self._end
        raise ValueError(f"reference time t = {t!r} s is NaN")
