"""Dense verification of a plan against the mission: eqs. (12), (9), (25), (26), (28) at many times."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.mission.model import Mission
from gcs.planning.plan import Plan

N_DENSE = 20001


@dataclass(frozen=True)
class DenseCheck:
    """What the plan does, measured at n_times equally spaced times over [t0, tf]."""

    n_times: int
    max_eps_deg: float  # max of eq. (12) over time (bounds |roll| and |pitch| for any yaw, eq. 11)
    t_max_eps_s: float
    min_thrust_m_s2: float  # eq. (9)
    max_thrust_m_s2: float
    max_abs_acc_m_s2: tuple[float, float, float]  # max |q_ddot| per axis, used by the bound design (46)
    max_waypoint_error_m: float  # (28) and the end positions of (25)-(26)
    max_boundary_velocity_error_m_s: float  # (25)-(26)
    max_boundary_acceleration_error_m_s2: float  # (25)-(26)
    violations: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.violations


def dense_check(plan: Plan, mission: Mission, n_times: int = N_DENSE, tol: float = 1e-6) -> DenseCheck:
    """Evaluate the plan at n_times points and compare with the mission's constraints (29)-(30)."""
    g = mission.g
    t = np.linspace(plan.t0_s, plan.tf_s, n_times)
    acc = plan.evaluate(t, 2)
    k3 = acc[:, 2] + g
    kxy = np.hypot(acc[:, 0], acc[:, 1])
    eps = np.arctan2(kxy, np.abs(k3))  # (12) == (14)
    thrust = np.sqrt(kxy**2 + k3**2)  # (9)
    i_eps = int(np.argmax(eps))
    wp_t = np.asarray(mission.waypoint_times_s)
    wp_err = float(np.max(np.linalg.norm(plan.evaluate(wp_t) - np.asarray(mission.waypoints_W), axis=1)))
    ends = np.array([plan.t0_s, plan.tf_s])
    b = mission.boundary
    v_err = float(np.max(np.abs(plan.evaluate(ends, 1) - np.array([b.v0_W, b.vf_W]))))
    a_err = float(np.max(np.abs(plan.evaluate(ends, 2) - np.array([b.a0_W, b.af_W]))))
    result = {
        "max_eps_deg": math.degrees(float(eps[i_eps])),
        "t_max_eps_s": float(t[i_eps]),
        "min_thrust_m_s2": float(thrust.min()),
        "max_thrust_m_s2": float(thrust.max()),
        "max_abs_acc_m_s2": tuple(float(v) for v in np.max(np.abs(acc), axis=0)),
        "max_waypoint_error_m": wp_err,
        "max_boundary_velocity_error_m_s": v_err,
        "max_boundary_acceleration_error_m_s2": a_err,
    }
    violations = []
    eps_d_deg = math.degrees(mission.eps_d)
    if result["max_eps_deg"] > eps_d_deg + 1e-9:
        violations.append(
            f"tilt bound eps(t) reaches {result['max_eps_deg']:.4f} deg > eps_d = {eps_d_deg:g} deg "
            f"at t = {result['t_max_eps_s']:.3f} s (eq. 29)"
        )
    lo, hi = g - mission.delta_g_m_s2, g + mission.delta_g_m_s2
    if result["min_thrust_m_s2"] < lo - 1e-9:
        violations.append(f"thrust reaches {result['min_thrust_m_s2']:.5f} m/s^2 < g - delta_g = {lo:.5f} (eq. 30)")
    if result["max_thrust_m_s2"] > hi + 1e-9:
        violations.append(f"thrust reaches {result['max_thrust_m_s2']:.5f} m/s^2 > g + delta_g = {hi:.5f} (eq. 30)")
    if wp_err > tol:
        violations.append(f"a waypoint is missed by {wp_err:.2e} m (eq. 28)")
    if v_err > tol or a_err > tol:
        violations.append(f"boundary conditions missed by {max(v_err, a_err):.2e} (eqs. 25-26)")
    return DenseCheck(n_times=n_times, violations=tuple(violations), **result)
