"""Offline planning of section 3: mission -> certified Plan + report, with clear infeasibility errors."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs.errors import InfeasiblePlanError, MissionError
from gcs.mission.model import Mission
from gcs.planning.plan import Plan
from gcs.planning.problem import LengthProblem, Limits, Structure
from gcs.planning.verify import DenseCheck, dense_check

_HINTS = {
    "tilt": "give more time between waypoints, a larger limits.eps_d_deg or more spline.control_points",
    "thrust_upper": "give more time between waypoints (less climb/turn acceleration) or a larger limits.delta_g",
    "thrust_lower": "give more time between waypoints (less descent acceleration) or a larger limits.delta_g",
}
_NAMES = {
    "tilt": "the tilt limit eps(t) <= eps_d (eq. 29)",
    "thrust_upper": "the thrust ceiling T <= g + delta_g (eq. 30)",
    "thrust_lower": "the thrust floor T >= g - delta_g (eq. 30)",
}


@dataclass(frozen=True)
class PlanReport:
    """What the planner did and what the plan does."""

    mode: str
    cost: float  # eq. (32): integral of |xi_dot|^2 dt [m^2/s]
    solver_status: str
    iterations: int
    solve_time_s: float  # IPOPT wall time of the solve
    build_time_s: float  # time to build the program (0 when it came from the cache)
    plan_time_s: float  # whole plan() call: build (if any) + solve + dense check
    dense: DenseCheck


def structure_of(mission: Mission) -> Structure:
    sp = mission.spline
    return Structure(
        degree=sp.degree,
        n_ctrl=sp.n_control_points,
        waypoint_times_s=tuple(mission.waypoint_times_s),
        mode=sp.constraint_mode,
        n_samples=sp.n_samples,
        refine=sp.refine,
    )


def equality_data(mission: Mission) -> np.ndarray:
    """Right-hand sides W of the equality rows, in the order LengthProblem uses: (25), (26), (28)."""
    w = mission.waypoints_W
    b = mission.boundary
    return np.array([w[0], b.v0_W, b.a0_W, w[-1], b.vf_W, b.af_W, *w[1:-1]], dtype=float)


class Planner:
    """Plans missions; keeps the built programs so that re-planning the same structure only solves.

    The cache is per Planner instance (no module state); the solve always starts from the same
    equality-constrained minimum, so a result never depends on what was planned before.
    """

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self._problems: dict[Structure, LengthProblem] = {}
        self._clock = clock

    def problem(self, mission: Mission) -> tuple[LengthProblem, float]:
        s = structure_of(mission)
        if s in self._problems:
            return self._problems[s], 0.0
        t = self._clock()
        try:
            prob = LengthProblem(s)
        except ValueError as exc:
            raise MissionError(
                f"{mission.source}: spline.control_points = {s.n_ctrl}: {exc}; "
                f"use more control points (at least {6 + len(s.waypoint_times_s) - 2 + 1})"
            ) from None
        self._problems[s] = prob
        return prob, self._clock() - t

    def plan(self, mission: Mission) -> tuple[Plan, PlanReport]:
        """Solve (32) for the mission and verify densely; raises InfeasiblePlanError if it cannot be met."""
        t_start = self._clock()
        prob, build_s = self.problem(mission)
        lim = Limits(eps_d=mission.eps_d, delta_g=mission.delta_g_m_s2, g=mission.g)
        sol = prob.solve(equality_data(mission), lim)
        name, amount, where = sol.worst
        if not sol.success and amount > 1e-7:
            times = mission.waypoint_times_s
            seg = max(0, min(len(times) - 2, int(np.searchsorted(times, where, side="right")) - 1))
            raise InfeasiblePlanError(
                f"{mission.source}: mission is infeasible: {_NAMES[name]} cannot be met between waypoints "
                f"{seg} and {seg + 1} (violated by {amount:.3g} m/s^2 near t = {where:.2f} s, solver: {sol.status}); "
                f"{_HINTS[name]}"
            )
        plan = Plan(
            degree=mission.spline.degree,
            knots=prob.knots,
            control_points=sol.control_points,
            waypoint_times_s=tuple(mission.waypoint_times_s),
        )
        check = dense_check(plan, mission)
        report = PlanReport(
            mode=prob.structure.mode,
            cost=sol.cost,
            solver_status=sol.status,
            iterations=sol.iterations,
            solve_time_s=sol.solve_time_s,
            build_time_s=build_s,
            plan_time_s=self._clock() - t_start,
            dense=check,
        )
        return plan, report


def eps_deg(x: float) -> str:
    return f"{math.degrees(x):.4f} deg"
