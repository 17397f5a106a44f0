"""The 16-bit thrust curve the tracker uses (protocols.thrust, Förster 2015 per motor, 4 motors / m)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.thrust import DEFAULT_MASS_KG, FORSTER_A, FORSTER_B, FORSTER_C, THRUST16_MAX, ThrustCurve

CURVE = ThrustCurve()


@settings(max_examples=5000, deadline=None)
@given(st.integers(0, THRUST16_MAX))
def test_round_trip_command_to_thrust_and_back(c):
    t = CURVE.normalized_thrust(c)
    assert abs(CURVE.command(t) - c) < 1e-6
    assert CURVE.thrust16(t) == (c, False)


@settings(max_examples=3000, deadline=None)
@given(st.floats(CURVE.normalized_thrust(0.0), CURVE.t_max_m_s2))
def test_round_trip_thrust_to_command_and_back(t):
    assert math.isclose(CURVE.normalized_thrust(CURVE.command(t)), t, rel_tol=1e-12)


def test_monotonic_over_the_whole_range():
    c = np.arange(THRUST16_MAX + 1, dtype=float)
    t = 4.0 * ((FORSTER_A * c + FORSTER_B) * c + FORSTER_C) / DEFAULT_MASS_KG
    assert np.all(np.diff(t) > 0.0)
    assert np.allclose([CURVE.normalized_thrust(x) for x in c[::997]], t[::997], rtol=1e-14)


def test_hover_value_and_limit_for_the_documented_mass():
    # m = 31.66 g: each motor carries m g / 4; solve A c^2 + B c + C = m g / 4 independently
    f = DEFAULT_MASS_KG * 9.81 / 4.0
    c = (-FORSTER_B + math.sqrt(FORSTER_B**2 - 4.0 * FORSTER_A * (FORSTER_C - f))) / (2.0 * FORSTER_A)
    assert CURVE.hover_thrust16 == round(c)
    assert 40000 < CURVE.hover_thrust16 < 41500  # 40621
    # full command reproduces the paper's T_limit = 20.18 m/s^2 (section 2, eq. (4))
    assert abs(CURVE.t_max_m_s2 - 20.18) < 0.005


def test_clamping_is_reported():
    assert CURVE.thrust16(25.0) == (THRUST16_MAX, True)
    assert CURVE.thrust16(-1.0) == (0, True)
    assert CURVE.thrust16(9.81)[1] is False
