"""Clamped B-splines as linear maps of their control points, section 3.1 (eqs. 18-24).

Degree p here is the paper's order d minus one (B_{i,1} is piecewise constant). All functions are
pure numpy; a spline is (knots, control points, degree) exactly as scipy.interpolate.BSpline takes it.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def clamped_uniform_knots(t0: float, tf: float, degree: int, n_ctrl: int) -> Array:
    """Knot vector of eq. (20): t0 and tf repeated degree+1 times, interior knots equally spaced."""
    if n_ctrl < degree + 1:
        raise ValueError(f"a degree-{degree} B-spline needs at least {degree + 1} control points, got {n_ctrl}")
    if not tf > t0:
        raise ValueError(f"spline interval [{t0}, {tf}] is empty")
    n_interior = n_ctrl - degree - 1
    interior = np.linspace(t0, tf, n_interior + 2)[1:-1]
    return np.concatenate([np.full(degree + 1, t0), interior, np.full(degree + 1, tf)])


END_ULPS = 64  # how many units in the last place of max(|t0|, |tf|) still count as "at the end"


def snap_to_ends(t: Array, t0: float, tf: float) -> Array:
    """t with the values within rounding of t0 or tf (END_ULPS ulps) set exactly to t0 or tf."""
    tol = END_ULPS * np.spacing(max(abs(t0), abs(tf), 1.0))
    t = np.where(np.abs(t - tf) <= tol, tf, t)
    return np.where(np.abs(t - t0) <= tol, t0, t)


def basis_matrix(knots: Array, degree: int, t: Array | float) -> Array:
    """B_{i,degree}(t) for every i (columns) and every t (rows), the recursion of eq. (19a)-(19b).

    The last non-empty knot interval is closed on the right so that t = t_f is inside the spline, and
    a t within rounding of an end (END_ULPS units in the last place of the span) is that end: a
    Greville point computed as 24.695000000000004 for t_f = 24.695 must not get a zero row.
    """
    knots = np.asarray(knots, dtype=float)
    t = snap_to_ends(np.atleast_1d(np.asarray(t, dtype=float)), float(knots[0]), float(knots[-1]))
    n_int = len(knots) - 1
    last = int(np.nonzero(knots[1:] > knots[:-1])[0][-1])
    # (19a): indicator of [tau_i, tau_{i+1}); the last non-empty interval also takes t = tau_m.
    B = ((knots[:-1][None, :] <= t[:, None]) & (t[:, None] < knots[1:][None, :])).astype(float)
    B[t == knots[last + 1], last] = 1.0
    for d in range(1, degree + 1):
        n_b = n_int - d
        left_den = knots[d : d + n_b] - knots[:n_b]
        right_den = knots[d + 1 : d + 1 + n_b] - knots[1 : 1 + n_b]
        with np.errstate(divide="ignore", invalid="ignore"):
            left = np.where(left_den > 0, (t[:, None] - knots[:n_b]) / left_den, 0.0)
            right = np.where(right_den > 0, (knots[d + 1 : d + 1 + n_b] - t[:, None]) / right_den, 0.0)
        B = left * B[:, :n_b] + right * B[:, 1 : 1 + n_b]  # (19b)
    return B


def derivative_matrix(knots: Array, degree: int) -> Array:
    """M of eq. (24) in control-point form: the derivative's control points are D @ P.

    The derivative of a degree-p spline on `knots` is a degree-(p-1) spline on knots[1:-1] with
    control points Q_i = p (P_{i+1} - P_i) / (tau_{i+p+1} - tau_{i+1}).
    """
    n_ctrl = len(knots) - degree - 1
    D = np.zeros((n_ctrl - 1, n_ctrl))
    for i in range(n_ctrl - 1):
        span = knots[i + degree + 1] - knots[i + 1]
        if span > 0:
            D[i, i] = -degree / span
            D[i, i + 1] = degree / span
    return D


def derivative_chain(knots: Array, degree: int, order: int) -> tuple[Array, Array, int]:
    """(knots, map, degree) of the order-th derivative: its control points are map @ P, eq. (24)."""
    M = np.eye(len(knots) - degree - 1)
    k, p = np.asarray(knots, dtype=float), degree
    for _ in range(order):
        M = derivative_matrix(k, p) @ M
        k, p = k[1:-1], p - 1
    return k, M, p


def gram_matrix(knots: Array, degree: int) -> Array:
    """G_ij = integral of B_i(t) B_j(t) dt over the whole knot span (exact Gauss-Legendre quadrature)."""
    nodes, weights = np.polynomial.legendre.leggauss(degree + 1)
    breaks = np.unique(knots)
    a, b = breaks[:-1], breaks[1:]
    t = (0.5 * (b - a)[:, None] * nodes[None, :] + 0.5 * (a + b)[:, None]).ravel()
    w = (0.5 * (b - a)[:, None] * weights[None, :]).ravel()
    B = basis_matrix(knots, degree, t)
    return B.T @ (w[:, None] * B)


def greville(knots: Array, degree: int) -> Array:
    """Greville abscissae: the averages of degree consecutive interior knots (one per control point)."""
    n_ctrl = len(knots) - degree - 1
    if degree == 0:
        g = 0.5 * (knots[:-1] + knots[1:])
    else:
        g = np.array([knots[i + 1 : i + degree + 1].mean() for i in range(n_ctrl)])
    # A mean of copies of t_f can round one ulp above t_f: the abscissae stay in [t0, tf].
    return np.clip(g, knots[0], knots[-1])


def refine_knots(knots: Array, factor: int) -> Array:
    """Split every non-empty knot interval into `factor` equal parts (knot insertion)."""
    if factor < 1:
        raise ValueError(f"refinement factor must be >= 1, got {factor}")
    breaks = np.unique(knots)
    new = [np.linspace(a, b, factor + 1)[1:-1] for a, b in itertools.pairwise(breaks)]
    return np.sort(np.concatenate([knots, *new]))


def refinement_matrix(knots: Array, degree: int, fine_knots: Array) -> Array:
    """R with P_fine = R @ P for the same curve on the finer knots (exact: the old space is a subspace).

    Found by collocation at the fine Greville points, where the fine basis matrix is invertible
    (Schoenberg-Whitney), so R = B_fine(g)^-1 B_coarse(g).
    """
    g = greville(fine_knots, degree)
    return np.linalg.solve(basis_matrix(fine_knots, degree, g), basis_matrix(knots, degree, g))


def piecewise_taylor(knots: Array, degree: int, ctrl: Array) -> tuple[Array, Array]:
    """Per-interval Taylor coefficients: (breaks, C) with C[j, r, axis] = (d^r/dt^r curve)(breaks[j]) / r!.

    On [breaks[j], breaks[j+1]] the curve is sum_r C[j, r] (t - breaks[j])^r; used for fast scalar evaluation.
    """
    breaks = np.unique(knots)
    left = breaks[:-1]
    C = np.zeros((len(left), degree + 1, ctrl.shape[1]))
    k, M, p = np.asarray(knots, dtype=float), np.eye(len(knots) - degree - 1), degree
    for r in range(degree + 1):
        C[:, r, :] = basis_matrix(k, p, left) @ (M @ ctrl) / math.factorial(r)
        if r < degree:
            M = derivative_matrix(k, p) @ M
            k, p = k[1:-1], p - 1
    return breaks, C
