"""The constrained minimal-length problem (32) as a CasADi/IPOPT program, built once per structure.

Decision variables: the control points P of eq. (21). The linear equalities (25), (26), (28) are
eliminated exactly, P = P_p(W) + N Z with N a null-space basis of the equality map, so IPOPT only
sees the free coordinates Z and the inequalities on the acceleration k = P_acc + g e_z:

- certified: on the control points of the acceleration spline after knot refinement (linear in P),
  the convex set  |k_xy| <= tan(eps_d) k3,  |k| <= g + delta_g,  k3 >= g - delta_g.  The convex-hull
  property of B-splines (section 3.1, property 2) then gives (29)-(30) for every t.
- sampled: the paper's polytope (31) at N sample times; in (K1, K2) = (k1^2 + k2^2, k3^2) it is
  K1 <= tan^2(eps_d) K2 and (g - delta_g)^2 <= K1 + K2 <= (g + delta_g)^2. Nothing holds between samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from gcs.planning.bspline import (
    Array,
    basis_matrix,
    clamped_uniform_knots,
    derivative_chain,
    gram_matrix,
    greville,
    refine_knots,
    refinement_matrix,
)

IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-9,
    "ipopt.constr_viol_tol": 1e-10,
    "ipopt.max_iter": 500,
    "ipopt.mu_strategy": "adaptive",
    "print_time": False,
    "record_time": True,
    "expand": True,
}


@dataclass(frozen=True)
class Structure:
    """What fixes the shape of the program (everything else is a parameter of the solve)."""

    degree: int
    n_ctrl: int
    waypoint_times_s: tuple[float, ...]
    mode: str  # "certified" | "sampled"
    n_samples: int
    refine: int


@dataclass(frozen=True)
class Limits:
    """The numbers of (29)-(31)."""

    eps_d: float  # rad
    delta_g: float  # m/s^2
    g: float  # m/s^2


@dataclass(frozen=True)
class Solution:
    control_points: Array
    cost: float
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    worst: tuple[str, float, float]  # (constraint group, worst violation, time or parameter of it)


class LengthProblem:
    """Problem (32) for one Structure; solve() can be called many times with different data."""

    def __init__(self, s: Structure) -> None:
        self.structure = s
        times = s.waypoint_times_s
        t0, tf = times[0], times[-1]
        p = s.degree
        self.knots = clamped_uniform_knots(t0, tf, p, s.n_ctrl)
        k1, D1, p1 = derivative_chain(self.knots, p, 1)
        k2, D2, p2 = derivative_chain(self.knots, p, 2)
        ends = np.array([t0, tf])
        B0 = basis_matrix(self.knots, p, ends)
        V0 = basis_matrix(k1, p1, ends) @ D1
        A0 = basis_matrix(k2, p2, ends) @ D2
        Bw = basis_matrix(self.knots, p, np.array(times[1:-1]))
        # Rows: xi(t0), xi_dot(t0), xi_ddot(t0), xi(tf), xi_dot(tf), xi_ddot(tf), waypoints (25), (26), (28).
        E = np.vstack([B0[:1], V0[:1], A0[:1], B0[1:], V0[1:], A0[1:], Bw])
        if np.linalg.matrix_rank(E) < E.shape[0]:
            raise ValueError(
                f"{E.shape[0]} equality conditions (boundary + waypoints) but the spline of "
                f"{s.n_ctrl} control points can only meet {np.linalg.matrix_rank(E)} of them"
            )
        self.E = E
        self.E_pinv = np.linalg.pinv(E)
        _, _, vt = np.linalg.svd(E)
        self.N = vt[E.shape[0] :].T  # null space of E, (n_ctrl, n_free)
        n_free = self.N.shape[1]
        if n_free == 0:
            raise ValueError("the spline has no freedom left after the boundary and waypoint conditions")
        H = D1.T @ gram_matrix(k1, p1) @ D1  # cost (32): integral of |xi_dot|^2
        self.H = 0.5 * (H + H.T)
        if s.mode == "certified":
            fine = refine_knots(k2, s.refine)
            self.C = refinement_matrix(k2, p2, fine) @ D2
            self.constraint_params = greville(fine, p2)  # where each refined control point acts
        else:
            ts = np.linspace(t0, tf, s.n_samples)
            self.C = basis_matrix(k2, p2, ts) @ D2
            self.constraint_params = ts
        self.CN = self.C @ self.N
        self.HN = self.N.T @ self.H @ self.N
        self._build(n_free)

    def _build(self, n_free: int) -> None:
        nc = self.C.shape[0]
        Z = ca.MX.sym("Z", n_free, 3)
        Qp = ca.MX.sym("Qp", nc, 3)  # acceleration + g e_z of the particular solution
        L = ca.MX.sym("L", n_free, 3)  # linear cost term
        tan2 = ca.MX.sym("tan2")
        Q = Qp + ca.mtimes(ca.DM(self.CN), Z)
        sq = Q * Q
        kxy2 = sq[:, 0] + sq[:, 1]
        k3sq = sq[:, 2]
        cost = ca.sum1(ca.sum2(Z * ca.mtimes(ca.DM(self.HN), Z))) + 2.0 * ca.sum1(ca.sum2(Z * L))
        groups = [kxy2 - tan2 * k3sq, kxy2 + k3sq]
        if self.structure.mode == "certified":
            groups.append(Q[:, 2])
        g = ca.vertcat(*groups)
        x = ca.reshape(Z, -1, 1)
        par = ca.vertcat(ca.reshape(Qp, -1, 1), ca.reshape(L, -1, 1), tan2)
        self._solver = ca.nlpsol("length", "ipopt", {"x": x, "p": par, "f": cost, "g": g}, IPOPT_OPTIONS)
        self._nc = nc

    def bounds(self, lim: Limits) -> tuple[Array, Array]:
        nc = self._nc
        hi2, lo2 = (lim.g + lim.delta_g) ** 2, (lim.g - lim.delta_g) ** 2
        lbg = [np.full(nc, -np.inf)]
        ubg = [np.zeros(nc)]
        if self.structure.mode == "certified":
            lbg += [np.full(nc, -np.inf), np.full(nc, lim.g - lim.delta_g)]
            ubg += [np.full(nc, hi2), np.full(nc, np.inf)]
        else:
            lbg += [np.full(nc, lo2)]
            ubg += [np.full(nc, hi2)]
        return np.concatenate(lbg), np.concatenate(ubg)

    def particular(self, W: Array) -> Array:
        """Control points meeting the equalities with the least cost (the start point of IPOPT)."""
        Pp = self.E_pinv @ W
        L = self.N.T @ self.H @ Pp
        return Pp + self.N @ np.linalg.solve(self.HN, -L)

    def solve(self, W: Array, lim: Limits) -> Solution:
        """Solve (32) for the equality data W (rows as E) and the limits; never raises on infeasibility."""
        Pp = self.E_pinv @ W
        L = self.N.T @ self.H @ Pp
        Qp = self.C @ Pp
        Qp[:, 2] += lim.g
        z0 = np.linalg.solve(self.HN, -L)
        par = np.concatenate([Qp.ravel(order="F"), L.ravel(order="F"), [math.tan(lim.eps_d) ** 2]])
        lbg, ubg = self.bounds(lim)
        res = self._solver(x0=z0.ravel(order="F"), p=par, lbg=lbg, ubg=ubg)
        stats = self._solver.stats()
        Z = np.asarray(res["x"]).reshape(z0.shape, order="F")
        P = Pp + self.N @ Z
        cost = float(np.sum(P * (self.H @ P)))
        return Solution(
            control_points=P,
            cost=cost,
            status=str(stats["return_status"]),
            success=bool(stats["success"]),
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=float(stats["t_wall_total"]),
            worst=self.worst_violation(P, lim),
        )

    def worst_violation(self, P: Array, lim: Limits) -> tuple[str, float, float]:
        """The most violated constraint group at P: (name, amount > 0 if violated, where)."""
        Q = self.C @ P
        Q[:, 2] += lim.g
        kxy = np.hypot(Q[:, 0], Q[:, 1])
        norm = np.linalg.norm(Q, axis=1)
        checks = {
            "tilt": kxy - math.tan(lim.eps_d) * Q[:, 2],
            "thrust_upper": norm - (lim.g + lim.delta_g),
            "thrust_lower": (lim.g - lim.delta_g) - (Q[:, 2] if self.structure.mode == "certified" else norm),
        }
        name, values = max(checks.items(), key=lambda kv: float(np.max(kv[1])))
        i = int(np.argmax(values))
        return name, float(values[i]), float(self.constraint_params[i])
