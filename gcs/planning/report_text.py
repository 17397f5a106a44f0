"""The human-readable report of `gcs plan`."""

from __future__ import annotations

import math

from gcs.planning import PlanResult


def format_report(result: PlanResult) -> str:
    """Margins, cost, timings, eps_c, U and gains, like the paper's Tables 1-2, and the verdict."""
    m, r, d, dr = result.mission, result.report, result.design, result.design_report
    c = r.dense
    eps_d = math.degrees(m.eps_d)
    lo, hi = m.g - m.delta_g_m_s2, m.g + m.delta_g_m_s2
    lines = [
        f"mission {m.name!r} ({m.source}): {len(m.waypoints_W)} waypoints over [{m.t0_s:g}, {m.tf_s:g}] s, "
        f"hover {m.hover_s:g} s",
        f"spline: degree {m.spline.degree}, {m.spline.n_control_points} control points, mode {r.mode}"
        + (f" (refine {m.spline.refine})" if r.mode == "certified" else f" ({m.spline.n_samples} samples)"),
        f"solver: {r.solver} {r.solver_status}, {r.iterations} iterations, "
        + ("" if r.duality_gap is None else f"duality gap {r.duality_gap:.1e} (rel {r.duality_gap_rel:.1e}), ")
        + f"solve {r.solve_time_s * 1e3:.1f} ms, "
        f"build {r.build_time_s * 1e3:.1f} ms, plan total {r.plan_time_s * 1e3:.1f} ms",
        f"cost (32) integral |xi_dot|^2 dt = {r.cost:.6f} m^2/s",
        f"dense check at {c.n_times} times:",
        f"  max eps(t) (12)   {c.max_eps_deg:8.4f} deg  <= eps_d {eps_d:g} deg"
        f"   margin {eps_d - c.max_eps_deg:+.4f} deg"
        f"  (at t = {c.t_max_eps_s:.3f} s)",
        f"  thrust (9)        [{c.min_thrust_m_s2:.4f}, {c.max_thrust_m_s2:.4f}] m/s^2"
        f" within [{lo:.4f}, {hi:.4f}]   margins {c.min_thrust_m_s2 - lo:+.4f} / {hi - c.max_thrust_m_s2:+.4f}",
        f"  waypoints (28)    max error {c.max_waypoint_error_m:.2e} m",
        f"  boundary (25-26)  max velocity error {c.max_boundary_velocity_error_m_s:.2e} m/s, "
        f"acceleration {c.max_boundary_acceleration_error_m_s2:.2e} m/s^2",
        "  max |q_ddot|      x {:.4f}  y {:.4f}  z {:.4f} m/s^2".format(*c.max_abs_acc_m_s2),
        "bound design (section 4.2):",
        f"  eps_c = {math.degrees(d.eps_c):.4f} deg ({'derived from' if dr.eps_c_derived else 'mission; must exceed'}"
        f" eq. 52: {dr.eps_c_min_deg:.4f} deg"
        + ("" if dr.eps_c_design_min_deg is None else f" and the design (47): {dr.eps_c_design_min_deg:.4f} deg")
        + ")",
        f"  T_limit = {d.thrust_limit_m_s2:g} m/s^2 (eq. 53 needs > {dr.thrust_limit_min_m_s2:.4f})",
        f"  tilt bound (49) {dr.tilt_bound_deg:.4f} deg <= eps_c;  thrust bound (50) {dr.thrust_bound_m_s2:.4f} m/s^2"
        f" <= T_limit",
        "  virtual input |  U_q [m/s^2] | K_q1 | K_q2   (cf. the paper's Table 2)",
    ]
    for i, q in enumerate("xyz"):
        lines.append(f"  u_{q}           | {d.U[i]:12.4f} | {d.k1[i]:4g} | {d.k2[i]:4g}")
    if result.ok:
        lines.append("OK: the plan meets every constraint at every checked time")
    else:
        lines.extend(f"VIOLATION: {v}" for v in c.violations)
    return "\n".join(lines)
