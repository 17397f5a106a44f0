"""Sigma (42), the varying limit (41), the nested saturation (40) and its error dynamics (44)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.saturation import error_dynamics_rhs, nested_saturation, saturation_limit, sigma

any_float = st.floats(allow_nan=False)  # includes +-inf
finite = st.floats(allow_nan=False, allow_infinity=False)
moderate = st.floats(-1e3, 1e3)
gain = st.floats(0.05, 20.0)
bound = st.floats(0.05, 9.0)


def naive_law(e: float, ed: float, a: float, U: float, k1: float, k2: float) -> float:
    """Eq. (40) written literally, with eq. (42) as sign(s) min(|s|, 1)."""
    lam = U - abs(a)

    def sig(s: float) -> float:
        return math.copysign(min(abs(s), 1.0), s)

    return a + lam * sig(k1 / lam * ed + 0.5 * sig(k2 / lam * ed + k1 * k2 / lam * e))


def test_sigma_known_values():
    assert sigma(0.0) == 0.0
    assert sigma(0.25) == 0.25
    assert sigma(-0.75) == -0.75
    assert sigma(1.0) == 1.0
    assert sigma(3.0) == 1.0
    assert sigma(-3.0) == -1.0
    assert sigma(math.inf) == 1.0
    assert sigma(-math.inf) == -1.0
    assert math.isnan(sigma(math.nan))


@settings(max_examples=3000, deadline=None)
@given(any_float)
def test_sigma_is_sign_times_min(s):
    assert sigma(s) == math.copysign(min(abs(s), 1.0), s)
    assert -1.0 <= sigma(s) <= 1.0
    assert sigma(-s) == -sigma(s)


def test_saturation_limit_eq41():
    assert saturation_limit(0.3, 0.7168) == 0.7168 - 0.3
    assert saturation_limit(-0.3, 0.7168) == 0.7168 - 0.3
    assert saturation_limit(0.0, 2.597) == 2.597


@settings(max_examples=5000, deadline=None)
@given(any_float, any_float, st.floats(0.0, 0.999), bound, gain, gain, st.booleans())
def test_nested_saturation_bounded_and_never_nan(e, ed, frac, U, k1, k2, neg):
    """Eq. (43): |u_q| <= U_q for any error (even +-inf), any reference strictly inside U."""
    a = (-1.0 if neg else 1.0) * frac * U
    u, lam, sat = nested_saturation(e, ed, a, U, k1, k2)
    assert math.isfinite(u)
    assert abs(u) <= U
    assert lam == U - abs(a)
    assert lam > 0.0
    # the corrective term has the sign of the errors when both agree
    if e >= 0.0 and ed >= 0.0:
        assert u >= a - 1e-12 * U
    if e <= 0.0 and ed <= 0.0:
        assert u <= a + 1e-12 * U
    if sat:
        assert abs(abs(u - a) - lam) <= 1e-9 * U


@settings(max_examples=3000, deadline=None)
@given(moderate, moderate, st.floats(0.0, 0.99), bound, gain, gain, st.booleans())
def test_nested_saturation_matches_eq40_literally(e, ed, frac, U, k1, k2, neg):
    a = (-1.0 if neg else 1.0) * frac * U
    u, lam, sat = nested_saturation(e, ed, a, U, k1, k2)
    assert math.isclose(u, naive_law(e, ed, a, U, k1, k2), rel_tol=1e-12, abs_tol=1e-12)
    outer = k1 / lam * ed + 0.5 * sigma(k2 / lam * ed + k1 * k2 / lam * e)
    if abs(abs(outer) - 1.0) > 1e-12:  # away from the boundary, where rounding decides
        assert sat == (abs(outer) > 1.0)


def test_nested_saturation_linear_region_is_pd():
    """Small errors: both sigmas linear, u = a + (K1 + K2/2) e_dot + K1 K2 / 2 e (a PD)."""
    e, ed, a, U, k1, k2 = 0.01, -0.02, 0.1, 0.7168, 1.0, 2.0
    u, _, sat = nested_saturation(e, ed, a, U, k1, k2)
    assert not sat
    assert math.isclose(u, a + (k1 + 0.5 * k2) * ed + 0.5 * k1 * k2 * e, rel_tol=1e-13)


def test_nested_saturation_saturates_at_lambda():
    u, lam, sat = nested_saturation(100.0, 0.0, 0.2, 0.7168, 1.0, 2.0)
    # inner sigma = 1, outer argument = 1/2: not saturated, u = a + lam / 2
    assert not sat
    assert math.isclose(u, 0.2 + 0.5 * (0.7168 - 0.2), rel_tol=1e-14)
    u, lam, sat = nested_saturation(100.0, 100.0, -0.2, 0.7168, 1.0, 2.0)
    assert sat
    assert math.isclose(u, -0.2 + lam, rel_tol=1e-14)
    u, lam, sat = nested_saturation(-1e308, 1e308, 0.0, 2.597, 2.0, 3.0)  # inf - inf avoided
    assert sat
    assert u == 2.597
    u, lam, sat = nested_saturation(-math.inf, 1e-3, 0.0, 2.597, 2.0, 3.0)
    assert math.isfinite(u)
    assert u < 0.0


def _rk4_error_dynamics(e, ed, lam, k1, k2, dt, n):
    """Vectorized RK4 of eq. (44) (law (40) on the double integrator (36))."""

    def f(x, xd):
        inner = np.clip(k2 / lam * xd + k1 * k2 / lam * x, -1.0, 1.0)
        return -lam * np.clip(k1 / lam * xd + 0.5 * inner, -1.0, 1.0)

    # Appendix B with e1 = K1 e + e_dot, e2 = e_dot, R1 = lam / K2, R2 = lam / (2 K1): the paper's
    # (B1) writes K_q2 e_q and R2 = lam/(2 K_q2); with (40) as printed the indices are the other way
    # round (they agree for K1 = K2). With the paper's R2 this check fails for K1 > K2.
    r2 = lam / (2.0 * k1)
    e2_max_after_entry = np.zeros_like(e)
    entered = np.abs(ed) <= r2
    v2_prev = ed * ed
    v2_increase_outside = np.zeros_like(e, dtype=bool)
    for _ in range(n):
        k1e, k1v = ed, f(e, ed)
        k2e, k2v = ed + 0.5 * dt * k1v, f(e + 0.5 * dt * k1e, ed + 0.5 * dt * k1v)
        k3e, k3v = ed + 0.5 * dt * k2v, f(e + 0.5 * dt * k2e, ed + 0.5 * dt * k2v)
        k4e, k4v = ed + dt * k3v, f(e + dt * k3e, ed + dt * k3v)
        e = e + dt / 6.0 * (k1e + 2 * k2e + 2 * k3e + k4e)
        ed = ed + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        v2 = ed * ed
        # Appendix B, first step: outside E2 = {|e2| <= R2}, V2 = e2^2 strictly decreases
        v2_increase_outside |= (~entered) & (v2 > v2_prev + 1e-12)
        entered |= np.abs(ed) <= r2
        e2_max_after_entry = np.where(entered, np.maximum(e2_max_after_entry, np.abs(ed)), 0.0)
        v2_prev = v2
    return e, ed, entered, e2_max_after_entry, r2, v2_increase_outside


def test_error_dynamics_globally_asymptotically_stable():
    """Appendix B: (44) converges from large random errors, for random lambda and gains."""
    rng = np.random.default_rng(20260214)
    m = 400
    lam = rng.uniform(0.5, 2.6, m)
    k1 = rng.uniform(0.5, 2.0, m)
    k2 = rng.uniform(0.5, 3.0, m)
    e0 = rng.uniform(-10.0, 10.0, m) * rng.choice([1.0, 0.1], m)
    ed0 = rng.uniform(-3.0, 3.0, m)
    # time scale: e_dot reaches E2 within about |ed0| / lam (e grows by <= ed0^2 / (2 lam) meanwhile),
    # then e1 = K1 e + e_dot shrinks at lam / 2, i.e. e at about R2 = lam / (2 K1): <= 200 s here.
    e, ed, entered, e2_after, r2, v2_up = _rk4_error_dynamics(e0, ed0, lam, k1, k2, 0.05, 8000)
    assert entered.all()
    assert not v2_up.any()
    # once inside E2, e2 stays inside (up to integration error)
    assert (e2_after <= r2 * (1.0 + 1e-3)).all()
    assert np.max(np.abs(e)) < 1e-4
    assert np.max(np.abs(ed)) < 1e-4
    # and the errors were really large compared to the linear region of the law
    assert np.max(np.abs(k1 * k2 / lam * e0)) > 50.0


def test_error_dynamics_rhs_is_minus_the_corrective_term():
    for e, ed, frac in ((0.3, -0.1, 0.2), (5.0, 2.0, -0.5), (-50.0, 0.0, 0.9)):
        U, k1, k2 = 0.7168, 1.0, 2.0
        a = frac * U
        u, lam, _ = nested_saturation(e, ed, a, U, k1, k2)
        # q_ddot = u (36) and e = q_ref - q: e_ddot = a_ref - u
        assert math.isclose(error_dynamics_rhs(e, ed, lam, k1, k2), a - u, rel_tol=1e-12, abs_tol=1e-15)


@settings(max_examples=500, deadline=None)
@given(finite, finite)
def test_error_dynamics_rhs_bounded_by_lambda(e, ed):
    lam = 0.5
    val = error_dynamics_rhs(min(max(e, -1e6), 1e6), min(max(ed, -1e6), 1e6), lam, 1.0, 2.0)
    assert abs(val) <= lam
