"""An infeasibility certificate of the certified program turned into words: what, where, by how much.

The certificate (gcs/planning/conic.py) proves that no spline of this size meets the certified set at
every refined control point. Its dual weights say which constraint families the proof uses and at
which refined points (hence which times, hence which waypoint segments). "By how much" is measured,
not guessed: the smallest eps_d (delta_g unchanged) and the smallest delta_g (eps_d unchanged) for which
the same program is solvable, each found by bisection on feasibility with the same solver.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from gcs.errors import InfeasiblePlanError
from gcs.planning.bspline import Array
from gcs.planning.conic import Certificate, ConicLengthProblem, ConicSolution
from gcs.planning.matrices import Limits, Structure, build_matrices

NAMES = {
    "tilt": "the tilt limit eps(t) <= eps_d (eq. 29)",
    "thrust_upper": "the thrust ceiling T <= g + delta_g (eq. 30)",
    "thrust_lower": "the thrust floor T >= g - delta_g (eq. 30)",
}
EPS_D_MAX_DEG = 80.0  # the largest eps_d the bisection tries
DG_MAX_OVER_G = 0.95  # the largest delta_g / g it tries (g - delta_g must stay > 0)
WHERE_SHARE = 1e-3  # a refined point takes part in the proof if its weight is above this share of the largest


class CertifiedInfeasibleError(InfeasiblePlanError):
    """The certified program is infeasible, proven by a checked certificate (exit code 2, one line)."""

    def __init__(self, message: str, verdict: Verdict, solution: ConicSolution) -> None:
        super().__init__(message)
        self.verdict = verdict
        self.solution = solution


@dataclass(frozen=True)
class Verdict:
    """The certificate's verdict: the families the proof leans on, the times, and the measured fixes."""

    family: str  # the family with the largest share of the certificate's weight
    shares: dict[str, float]  # family -> share of the weight (sums to 1)
    segment: int  # the waypoint segment (between waypoints i and i+1) with the largest share of the weight
    segment_share: float
    t_from_s: float  # where in that segment the weight is (points above WHERE_SHARE of its largest)
    t_to_s: float
    eps_d_needed_deg: float | None  # smallest eps_d that makes it solvable (None: none up to EPS_D_MAX_DEG)
    delta_g_needed_over_g: float | None  # smallest delta_g / g that does (None: none up to DG_MAX_OVER_G)
    bty: float
    radius_m: float
    control_points_enough: int | None = None  # a larger spline tried that is solvable (None: not tried / none)


MORE_CONTROL_POINTS = (1.5, 2.0)  # spline sizes tried, as multiples of the mission's


def _solvable(prob: ConicLengthProblem, W: Array, lim: Limits) -> bool:
    return prob.solve(W, lim).solved


def _bisect(ok: Callable[[float], bool], lo: float, hi: float, tol: float) -> float | None:
    """Smallest x in (lo, hi] with ok(x), to tol, assuming ok is monotone; None if not ok(hi)."""
    if not ok(hi):
        return None
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def segment_of(times: tuple[float, ...], t: float) -> int:
    return max(0, min(len(times) - 2, int(np.searchsorted(times, t, side="right")) - 1))


def enough_control_points(structure: Structure, W: Array, lim: Limits) -> int | None:
    """The first of the larger spline sizes MORE_CONTROL_POINTS for which the certified program is solvable."""
    for factor in MORE_CONTROL_POINTS:
        n = math.ceil(structure.n_ctrl * factor)
        bigger = replace(structure, n_ctrl=n)
        if _solvable(ConicLengthProblem(build_matrices(bigger)), W, lim):
            return n
    return None


def verdict(
    prob: ConicLengthProblem,
    W: Array,
    lim: Limits,
    cert: Certificate,
    times: tuple[float, ...],
    structure: Structure | None = None,
) -> Verdict:
    """Read the certificate and measure the fixes (a few dozen solves: only for a rejected mission).

    With the structure given, larger splines are tried too (enough_control_points).
    """
    totals = {f: float(w.sum()) for f, w in cert.weight.items()}
    total = sum(totals.values()) or 1.0
    shares = {f: v / total for f, v in totals.items()}
    family = max(shares, key=lambda f: shares[f])
    w = sum(cert.weight.values())
    params = prob.constraint_params
    seg_of_point = np.array([segment_of(times, float(t)) for t in params])
    seg_weight = np.bincount(seg_of_point, weights=w, minlength=len(times) - 1)
    seg = int(np.argmax(seg_weight))
    in_seg = seg_of_point == seg
    idx = np.nonzero(in_seg & (w > WHERE_SHARE * float(w[in_seg].max())))[0]
    eps_need = dg_need = None
    if shares["tilt"] > 1e-9:
        eps_deg = math.degrees(lim.eps_d)
        eps_need = _bisect(
            lambda e: _solvable(prob, W, replace(lim, eps_d=math.radians(e))), eps_deg, EPS_D_MAX_DEG, 0.005
        )
    if shares["thrust_upper"] + shares["thrust_lower"] > 1e-9:
        dg = lim.delta_g / lim.g
        dg_need = _bisect(lambda d: _solvable(prob, W, replace(lim, delta_g=d * lim.g)), dg, DG_MAX_OVER_G, 1e-4)
    return Verdict(
        family=family,
        shares=shares,
        segment=seg,
        segment_share=float(seg_weight[seg] / max(float(seg_weight.sum()), 1e-300)),
        t_from_s=float(params[idx.min()]),
        t_to_s=float(params[idx.max()]),
        eps_d_needed_deg=eps_need,
        delta_g_needed_over_g=dg_need,
        bty=cert.bty,
        radius_m=cert.radius_m,
        control_points_enough=None if structure is None else enough_control_points(structure, W, lim),
    )


def verdict_text(v: Verdict, eps_d: float, delta_g_over_g: float, n_ctrl: int, refine: int) -> str:
    """One line: what cannot be met, where, by how much, and what to change."""
    where = f"between waypoints {v.segment} and {v.segment + 1}"
    eps_deg = math.degrees(eps_d)
    fixes, nots = [], []
    if v.eps_d_needed_deg is not None:
        need = math.ceil(v.eps_d_needed_deg * 100.0) / 100.0
        fixes.append(f"limits.eps_d_deg >= {need:.2f} ({need - eps_deg:.2f} deg more than {eps_deg:g})")
    elif v.shares["tilt"] > 1e-9:
        nots.append(f"no eps_d up to {EPS_D_MAX_DEG:g} deg")
    if v.delta_g_needed_over_g is not None:
        need = math.ceil(v.delta_g_needed_over_g * 1000.0) / 1000.0
        fixes.append(f"limits.delta_g_over_g >= {need:.3f} (now {delta_g_over_g:.3g})")
    elif v.shares["thrust_upper"] + v.shares["thrust_lower"] > 1e-9:
        nots.append(f"no delta_g up to {DG_MAX_OVER_G:g} g")
    if v.control_points_enough is not None:
        fixes.append(f"spline.control_points: {v.control_points_enough} (now {n_ctrl})")
    how = "it would take " + " or ".join(fixes) if fixes else "neither a larger eps_d nor delta_g alone would do"
    if nots and fixes:
        how += " (" + ", ".join(nots) + " would)"
    involved = ", ".join(f"{f} {s:.0%}" for f, s in sorted(v.shares.items(), key=lambda kv: -kv[1]) if s >= 0.005)
    return (
        f"mission is infeasible: {NAMES[v.family]} cannot be met {where} (t = {v.t_from_s:.2f}-{v.t_to_s:.2f} s, "
        f"{v.segment_share:.0%} of the proof) by any spline of {n_ctrl} control points (refine {refine}): "
        f"clarabel's infeasibility certificate, checked (weight {involved}; it rules out every spline with "
        f"control points within {v.radius_m:.1e} m); {how}; give more time {where}, a larger limits.eps_d_deg "
        f"or delta_g, or more spline.control_points"
    )
