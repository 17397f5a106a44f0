"""B-spline basis (19)-(20), derivatives (24), endpoint interpolation (23), refinement and Gram matrices."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from gcs.planning.bspline import (
    basis_matrix,
    clamped_uniform_knots,
    derivative_chain,
    gram_matrix,
    piecewise_taylor,
    refine_knots,
    refinement_matrix,
    snap_to_ends,
)

shapes = st.tuples(st.integers(1, 7), st.integers(0, 12)).map(lambda dn: (dn[0], dn[0] + 1 + dn[1]))


@settings(max_examples=300, deadline=None)
@given(shapes, st.floats(-5, 5), st.floats(0.5, 30), st.lists(st.floats(0, 1), min_size=1, max_size=20))
def test_partition_of_unity_and_nonnegativity(shape, t0, span, fractions):
    degree, n = shape
    knots = clamped_uniform_knots(t0, t0 + span, degree, n)
    t = t0 + span * np.array(fractions)
    B = basis_matrix(knots, degree, t)
    assert B.shape == (len(t), n)
    assert np.all(B >= -1e-15)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-12)


def test_knot_vector_of_eq_20():
    k = clamped_uniform_knots(0.0, 15.0, 5, 20)
    assert len(k) == 20 + 5 + 1
    np.testing.assert_array_equal(k[:6], 0.0)
    np.testing.assert_array_equal(k[-6:], 15.0)
    np.testing.assert_allclose(np.diff(k[5:-5]), 15.0 / 15)  # interior knots equally spaced


@settings(max_examples=100, deadline=None)
@given(shapes, st.integers(0, 2**32 - 1))
def test_endpoint_interpolation_eq_23_and_scipy_agreement(shape, seed):
    degree, n = shape
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, 3))
    knots = clamped_uniform_knots(0.0, 4.0, degree, n)
    ends = basis_matrix(knots, degree, np.array([0.0, 4.0])) @ P
    np.testing.assert_allclose(ends[0], P[0], atol=1e-12)
    np.testing.assert_allclose(ends[1], P[-1], atol=1e-12)
    t = rng.uniform(0, 4, 50)
    np.testing.assert_allclose(basis_matrix(knots, degree, t) @ P, BSpline(knots, P, degree)(t), atol=1e-11)


@pytest.mark.parametrize(("degree", "order"), [(3, 1), (5, 1), (5, 2), (5, 3), (7, 2)])
def test_derivative_maps_eq_24_against_finite_differences(degree, order):
    rng = np.random.default_rng(degree * 10 + order)
    P = rng.normal(size=(12, 3))
    knots = clamped_uniform_knots(0.0, 10.0, degree, 12)
    k, M, p = derivative_chain(knots, degree, order)
    t = rng.uniform(0.5, 9.5, 40)
    h = 1e-3
    lower = (lambda tt: basis_matrix(k, p, tt) @ (M @ P)) if order == 1 else None
    k1, M1, p1 = derivative_chain(knots, degree, order - 1)

    def f(tt):
        return basis_matrix(k1, p1, tt) @ (M1 @ P)

    fd = (f(t + h) - f(t - h)) / (2 * h)
    exact = basis_matrix(k, p, t) @ (M @ P)
    np.testing.assert_allclose(exact, fd, atol=1e-5 * max(1.0, np.abs(exact).max()))
    if lower is not None:
        np.testing.assert_allclose(lower(t), exact)


@settings(max_examples=60, deadline=None)
@given(shapes, st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_refinement_is_exact_and_control_polygon_converges(shape, factor, seed):
    degree, n = shape
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, 2))
    knots = clamped_uniform_knots(0.0, 3.0, degree, n)
    fine = refine_knots(knots, factor)
    R = refinement_matrix(knots, degree, fine)
    t = np.linspace(0, 3, 101)
    np.testing.assert_allclose(basis_matrix(fine, degree, t) @ (R @ P), basis_matrix(knots, degree, t) @ P, atol=1e-10)
    np.testing.assert_allclose(R.sum(axis=1), 1.0, atol=1e-10)  # convex combinations of the old points
    assert np.all(R >= -1e-10)


@settings(max_examples=200, deadline=None)
@given(
    st.integers(2, 5),  # degree of the flat output
    st.integers(0, 14),  # control points beyond the least
    st.integers(1, 5),  # refinement factor
    st.floats(-50.0, 50.0, allow_nan=False),  # t0, not a round number
    st.floats(0.3, 80.0, allow_nan=False),  # duration, not a round number
)
def test_end_points_within_rounding_belong_to_the_last_interval(degree, extra, factor, t0, span):
    """The acceleration spline of any plan refines without a singular matrix, whatever t0 and tf are.

    The refined Greville points include t_f computed as a mean of copies of t_f, which can round one ulp
    above it (24.695000000000004 for 24.695); every basis row must still sum to 1 there.
    """
    n = degree + 1 + extra
    tf = t0 + span
    knots = clamped_uniform_knots(t0, tf, degree, n)
    k2, _, p2 = derivative_chain(knots, degree, min(2, degree))
    fine = refine_knots(k2, factor)
    R = refinement_matrix(k2, p2, fine)
    assert np.all(np.isfinite(R))
    np.testing.assert_allclose(R.sum(axis=1), 1.0, atol=1e-9)
    ulp = np.spacing(max(abs(t0), abs(tf), 1.0))
    near = np.array([t0, t0 - 3 * ulp, t0 + 3 * ulp, tf, tf - 3 * ulp, tf + 3 * ulp, tf + 40 * ulp])
    B = basis_matrix(fine, p2, near)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-9)
    # Snapped end points are the ends exactly: the last basis function is 1 at t_f and its neighbours.
    assert np.all(B[3:, -1] == 1.0)
    assert np.all(B[:2, 0] == 1.0)
    assert snap_to_ends(np.array([tf + 1e-6 * max(span, 1.0)]), t0, tf)[0] > tf  # far off is not snapped


def test_gram_matrix_is_the_integral_of_basis_products():
    knots = clamped_uniform_knots(0.0, 15.0, 4, 19)
    G = gram_matrix(knots, 4)
    t = np.linspace(0, 15, 300001)
    B = basis_matrix(knots, 4, t)
    w = np.full(len(t), 15 / 300000)
    w[[0, -1]] /= 2  # trapezoid
    np.testing.assert_allclose(G, B.T @ (w[:, None] * B), atol=1e-9)
    np.testing.assert_allclose(G.sum(), 15.0, rtol=1e-12)  # partition of unity integrated


def test_piecewise_taylor_matches_the_basis():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(20, 3))
    knots = clamped_uniform_knots(0.0, 15.0, 5, 20)
    breaks, C = piecewise_taylor(knots, 5, P)
    t = rng.uniform(0, 15, 500)
    j = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
    s = t - breaks[j]
    val = sum(C[j, r] * s[:, None] ** r for r in range(6))
    np.testing.assert_allclose(val, basis_matrix(knots, 5, t) @ P, atol=1e-12)
