"""The minimal-length problem (32) as a CasADi/IPOPT program, built once per structure.

Used for the sampled mode (its set (31) is not convex: IPOPT finds a local optimum) and, as the
baseline and the second method of tests/benchmarks/bench_planner.py, for the certified mode; the
planner solves the certified mode as a cone program (gcs/planning/conic.py).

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

from gcs.planning.bspline import Array
from gcs.planning.matrices import Limits, Structure, build_matrices, worst_violation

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
        m = build_matrices(s)
        self.knots, self.E, self.E_pinv, self.N, self.H = m.knots, m.E, m.E_pinv, m.N, m.H
        self.C, self.constraint_params = m.C, m.constraint_params
        self.CN = self.C @ self.N
        self.HN = self.N.T @ self.H @ self.N
        self._build(self.N.shape[1])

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
        return worst_violation(self.C, self.constraint_params, P, lim, self.structure.mode)
