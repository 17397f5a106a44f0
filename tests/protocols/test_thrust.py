"""The thrust rows of docs/frames.md: T [m/s^2] <-> thrust16 <-> MAVLink thrust 0..1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.thrust import (
    DEFAULT_MASS_KG,
    FORSTER_A,
    FORSTER_B,
    FORSTER_C,
    THRUST16_MAX,
    G,
    ThrustCurve,
    motor_command_for_force,
    motor_force_n,
)

FAST = settings(max_examples=200, deadline=None)
ALL_COMMANDS = np.arange(THRUST16_MAX + 1, dtype=float)


def test_forster_polynomial_known_values() -> None:
    assert motor_force_n(0) == FORSTER_C
    assert motor_force_n(65535) == pytest.approx(FORSTER_A * 65535**2 + FORSTER_B * 65535 + FORSTER_C, rel=1e-15)
    assert motor_force_n(65535) == pytest.approx(0.15971, abs=1e-5)  # about 16.3 g-force per motor


def test_thrust_curve_is_monotonic_over_every_command() -> None:
    curve = ThrustCurve()
    t = np.array([curve.normalized_thrust(c) for c in ALL_COMMANDS])
    assert np.all(np.diff(t) > 0)


def test_full_command_is_the_paper_thrust_limit_with_the_default_mass() -> None:
    assert ThrustCurve().t_max_m_s2 == pytest.approx(20.18, abs=0.01)
    assert ThrustCurve(DEFAULT_MASS_KG).normalized_thrust(THRUST16_MAX) == ThrustCurve().t_max_m_s2


def test_hover_thrust16_for_the_default_mass() -> None:
    # Independent: the positive root of 4 F(c) = m g.
    roots = np.roots([FORSTER_A, FORSTER_B, FORSTER_C - DEFAULT_MASS_KG * G / 4])
    c_hover = max(r.real for r in roots)
    curve = ThrustCurve()
    assert curve.hover_thrust16 == round(c_hover) == 40621
    slope = curve.normalized_thrust(40622) - curve.normalized_thrust(40621)
    assert abs(curve.normalized_thrust(curve.hover_thrust16) - G) <= slope / 2


@FAST
@given(st.floats(0.0, 65535.0))
def test_motor_force_inverse_round_trip(c: float) -> None:
    assert motor_command_for_force(motor_force_n(c)) == pytest.approx(c, abs=1e-6)


def test_force_below_idle_gives_zero_command() -> None:
    assert motor_command_for_force(FORSTER_C) == 0.0
    assert motor_command_for_force(0.0) == 0.0
    assert motor_command_for_force(-1.0) == 0.0


@FAST
@given(st.floats(0.01, 0.2), st.floats(0.0, 65535.0))
def test_forward_inverse_round_trip_for_any_mass(mass: float, c: float) -> None:
    curve = ThrustCurve(mass)
    assert curve.command(curve.normalized_thrust(c)) == pytest.approx(c, abs=1e-6)


@FAST
@given(st.integers(1, THRUST16_MAX))
def test_integer_command_round_trip(c: int) -> None:
    curve = ThrustCurve()
    assert curve.thrust16(curve.normalized_thrust(c)) == (c, False)


@FAST
@given(st.floats(0.5, 19.0))
def test_thrust16_rounds_to_the_nearest_command(t: float) -> None:
    curve = ThrustCurve()
    value, clamped = curve.thrust16(t)
    assert not clamped
    assert value == round(curve.command(t))
    assert curve.normalized_thrust(value - 0.5) <= t <= curve.normalized_thrust(value + 0.5)


def test_thrust16_clamps_and_says_so() -> None:
    curve = ThrustCurve()
    assert curve.thrust16(25.0) == (THRUST16_MAX, True)
    assert curve.thrust16(curve.t_max_m_s2) == (THRUST16_MAX, False)
    assert curve.thrust16(-1.0) == (0, True)
    assert curve.thrust16(0.0) == (0, True)  # the idle force F(0) > 0 cannot be undercut
    assert curve.thrust16(curve.normalized_thrust(0)) == (0, False)


@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf])
def test_thrust16_rejects_non_finite(t: float) -> None:
    with pytest.raises(ValueError, match="not finite"):
        ThrustCurve().thrust16(t)


@pytest.mark.parametrize("mass", [0.0, -0.03, math.nan, math.inf])
def test_bad_mass_is_rejected(mass: float) -> None:
    with pytest.raises(ValueError, match="positive finite"):
        ThrustCurve(mass)


def test_heavier_vehicle_needs_more_command_for_the_same_thrust() -> None:
    assert ThrustCurve(0.040).command(G) > ThrustCurve().command(G) > ThrustCurve(0.027).command(G)


def test_thrust16_to_mavlink_thrust01_is_exact_for_every_value_even_as_float32() -> None:
    # SET_ATTITUDE_TARGET.thrust is a float32 in 0..1 = thrust16 / 65535.
    c = np.arange(THRUST16_MAX + 1)
    thrust01 = (c / THRUST16_MAX).astype(np.float32)
    assert thrust01[0] == 0.0
    assert thrust01[-1] == 1.0
    np.testing.assert_array_equal(np.rint(thrust01.astype(np.float64) * THRUST16_MAX).astype(int), c)
