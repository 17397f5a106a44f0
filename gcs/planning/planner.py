"""Offline planning of section 3: mission -> certified Plan + report, with clear infeasibility errors.

Certified mode: the cone program of gcs/planning/conic.py (Clarabel, interior point): a global optimum
with its duality gap, or an infeasibility certificate turned into words (gcs/planning/infeasibility.py).
Sampled mode: the paper's set (31) is not convex (|k| >= g - delta_g), so it stays on IPOPT
(gcs/planning/problem.py), which finds a local optimum; `certified_solver="ipopt"` keeps the old
certified path for the benchmark's side-by-side run and the cross-check of certificates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gcs.errors import InfeasiblePlanError, MissionError
from gcs.mission.model import Mission
from gcs.planning.conic import ConicLengthProblem
from gcs.planning.infeasibility import CertifiedInfeasibleError, segment_of, verdict, verdict_text
from gcs.planning.matrices import Limits, Structure, build_matrices, tilt_excess_deg
from gcs.planning.plan import Plan
from gcs.planning.verify import DenseCheck, dense_check

if TYPE_CHECKING:
    from gcs.planning.problem import LengthProblem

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
    solve_time_s: float  # wall time of the solver's solve call
    build_time_s: float  # time to build the program (0 when it came from the cache)
    plan_time_s: float  # whole plan() call: build (if any) + solve + dense check
    dense: DenseCheck
    solver: str = "ipopt"  # "clarabel" (certified, interior-point conic) | "ipopt"
    duality_gap: float | None = None  # primal minus dual objective at the end (None: the solver has none)
    duality_gap_rel: float | None = None
    cone_backoff: float | None = None  # certified/clarabel: the fraction by which the cones were tightened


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
    """Right-hand sides W of the equality rows, in the order of gcs.planning.matrices: (25), (26), (28)."""
    w = mission.waypoints_W
    b = mission.boundary
    return np.array([w[0], b.v0_W, b.a0_W, w[-1], b.vf_W, b.af_W, *w[1:-1]], dtype=float)


def limits_of(mission: Mission) -> Limits:
    return Limits(eps_d=mission.eps_d, delta_g=mission.delta_g_m_s2, g=mission.g)


class Planner:
    """Plans missions; keeps the built programs so that re-planning the same structure only solves.

    The cache is per Planner instance (no module state); every solve starts from the solver's own
    default point, so a result never depends on what was planned before.
    """

    def __init__(self, clock: Callable[[], float] = time.perf_counter, certified_solver: str = "clarabel") -> None:
        if certified_solver not in ("clarabel", "ipopt"):
            raise ValueError(f"certified_solver must be 'clarabel' or 'ipopt', got {certified_solver!r}")
        self._problems: dict[Structure, ConicLengthProblem | LengthProblem] = {}
        self._clock = clock
        self.certified_solver = certified_solver

    def problem(self, mission: Mission) -> tuple[ConicLengthProblem | LengthProblem, float]:
        s = structure_of(mission)
        if s in self._problems:
            return self._problems[s], 0.0
        t = self._clock()
        try:
            if s.mode == "certified" and self.certified_solver == "clarabel":
                prob: ConicLengthProblem | LengthProblem = ConicLengthProblem(build_matrices(s), clock=self._clock)
            else:
                from gcs.planning.problem import LengthProblem  # CasADi: imported only where it is used

                prob = LengthProblem(s)
        except (ValueError, np.linalg.LinAlgError) as exc:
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
        if isinstance(prob, ConicLengthProblem):
            P, fields = self._solve_conic(prob, mission)
        else:
            P, fields = self._solve_ipopt(prob, mission)
        plan = Plan(
            degree=mission.spline.degree,
            knots=prob.knots,
            control_points=P,
            waypoint_times_s=tuple(mission.waypoint_times_s),
        )
        check = dense_check(plan, mission)
        report = PlanReport(
            mode=mission.spline.constraint_mode,
            build_time_s=build_s,
            plan_time_s=self._clock() - t_start,
            dense=check,
            **fields,
        )
        return plan, report

    def _solve_conic(self, prob: ConicLengthProblem, mission: Mission) -> tuple[np.ndarray, dict]:
        W, lim = equality_data(mission), limits_of(mission)
        sol = prob.solve(W, lim)
        if sol.control_points is None:
            sp = mission.spline
            if sol.certificate is not None:
                v = verdict(prob, W, lim, sol.certificate, tuple(mission.waypoint_times_s), structure_of(mission))
                text = verdict_text(v, mission.eps_d, mission.delta_g_m_s2 / mission.g, sp.n_control_points, sp.refine)
                raise CertifiedInfeasibleError(f"{mission.source}: {text}", v, sol)
            raise InfeasiblePlanError(
                f"{mission.source}: the certified program ({sp.n_control_points} control points, refine "
                f"{sp.refine}) was not solved and no infeasibility certificate was found (clarabel: {sol.status} "
                f"after {sol.iterations} iterations); try more spline.control_points or more time between waypoints"
            )
        return sol.control_points, {
            "cost": sol.cost,
            "solver_status": sol.status,
            "iterations": sol.iterations,
            "solve_time_s": sol.solve_time_s,
            "solver": "clarabel",
            "duality_gap": sol.gap_abs,
            "duality_gap_rel": sol.gap_rel,
            "cone_backoff": sol.backoff,
        }

    def _solve_ipopt(self, prob: LengthProblem, mission: Mission) -> tuple[np.ndarray, dict]:
        lim = limits_of(mission)
        sol = prob.solve(equality_data(mission), lim)
        name, amount, where = sol.worst
        if not sol.success and amount > 1e-7:
            seg = segment_of(tuple(mission.waypoint_times_s), where)
            if name == "tilt":
                excess, where = tilt_excess_deg(prob.C, prob.constraint_params, sol.control_points, lim)
                seg = segment_of(tuple(mission.waypoint_times_s), where)
                by = f"eps reaches {math.degrees(mission.eps_d) + excess:.3f} deg, {excess:.3g} deg over eps_d"
            else:
                by = f"violated by {amount:.3g} m/s^2"
            raise InfeasiblePlanError(
                f"{mission.source}: mission is infeasible: {_NAMES[name]} cannot be met between waypoints "
                f"{seg} and {seg + 1} ({by} near t = {where:.2f} s, solver: {sol.status}); {_HINTS[name]}"
            )
        return sol.control_points, {
            "cost": sol.cost,
            "solver_status": sol.status,
            "iterations": sol.iterations,
            "solve_time_s": sol.solve_time_s,
            "solver": "ipopt",
        }
