"""Modified nested saturation of section 4.2: sigma (42), the varying limit (41) and the law (40).

Scalar float math: this runs once per axis in the tracker's hot path.

Numerical robustness (an implementation detail, not in the paper): the law is evaluated so that any
non-NaN e, e_dot (including +-inf from an overflowing subtraction) gives a finite u with |u| <= U,
never NaN. The outer term is short-circuited when |K1 e_dot / lambda| > 3/2, where the outer
sigma is +-1 whatever the inner term is (|inner| <= 1/2); otherwise the inner argument's e_dot term
is bounded, so no inf - inf can occur.
"""

from __future__ import annotations


def sigma(s: float) -> float:
    """Saturation sigma(s) = sign(s) min(|s|, 1), eq. (42). sigma(+-inf) = +-1; NaN propagates."""
    if s > 1.0:
        return 1.0
    if s < -1.0:
        return -1.0
    return s


def saturation_limit(a_ref: float, U: float) -> float:
    """Varying saturation limit lambda_q = U_q - |q_ddot_ref|, eq. (41). Positive inside the design."""
    return U - abs(a_ref)


def nested_saturation(
    e: float, e_dot: float, a_ref: float, U: float, k1: float, k2: float
) -> tuple[float, float, bool]:
    """Nested saturation, eq. (40), with the varying limit of eq. (41); bounded as in eq. (43).

    u_q = a_ref + lam sigma(K1/lam e_dot + 1/2 sigma(K2/lam e_dot + K1 K2/lam e)),  lam = U - |a_ref|.

    e = q_ref - q, e_dot = q_ref_dot - q_dot. Requires lam > 0, k1, k2 > 0 (the caller checks the
    design). Returns (u, lam, saturated_outer) where saturated_outer says the outer sigma clipped
    (|argument| > 1), i.e. the corrective term is at its limit lam.
    """
    lam = U - abs(a_ref)
    a = (k1 * e_dot) / lam
    if a > 1.5:
        sat, outer = True, 1.0
    elif a < -1.5:
        sat, outer = True, -1.0
    else:
        inner = (k2 * e_dot + (k1 * k2) * e) / lam
        if inner > 1.0:
            inner = 1.0
        elif inner < -1.0:
            inner = -1.0
        s = a + 0.5 * inner
        if s > 1.0:
            sat, outer = True, 1.0
        elif s < -1.0:
            sat, outer = True, -1.0
        else:
            sat, outer = False, s
    u = a_ref + lam * outer
    # |a_ref| + (U - |a_ref|) can round one ulp above U; the clamp keeps (39) exact in floats.
    if u > U:
        u = U
    elif u < -U:
        u = -U
    return u, lam, sat


def error_dynamics_rhs(e: float, e_dot: float, lam: float, k1: float, k2: float) -> float:
    """Closed-loop error acceleration e_ddot of eq. (44) (the law (40) fed into (36))."""
    return -lam * sigma(k1 / lam * e_dot + 0.5 * sigma(k2 / lam * e_dot + k1 * k2 / lam * e))
