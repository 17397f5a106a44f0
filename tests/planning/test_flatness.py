"""Flatness maps (6)-(9) against the forward dynamics (2), and Proposition 2.1 / Remark 3."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.flatness import (
    angle_bound,
    pitch_from_acc,
    roll_from_acc,
    thrust_from_acc,
    yaw_from_z4,
    z4_from_yaw,
    z4_pitch_extremal,
    z4_roll_extremal,
)

G = 9.81


def rotation_eq_1(phi, theta, psi):
    """R_WB of eq. (1) (roll-pitch-yaw XYZ): Rz(psi) Ry(theta) Rx(phi)."""
    c, s = math.cos, math.sin
    return np.array([
        [c(theta) * c(psi), s(phi) * s(theta) * c(psi) - c(phi) * s(psi), c(phi) * s(theta) * c(psi) + s(phi) * s(psi)],
        [c(theta) * s(psi), s(phi) * s(theta) * s(psi) + c(phi) * c(psi), c(phi) * s(theta) * s(psi) - s(phi) * c(psi)],
        [-s(theta), s(phi) * c(theta), c(phi) * c(theta)],
    ])


acc = st.floats(-8.0, 8.0, allow_nan=False)
k3s = st.floats(0.5, 25.0)
z4s = st.floats(-50.0, 50.0)


@settings(max_examples=3000, deadline=None)
@given(acc, acc, k3s, z4s)
def test_maps_6_to_9_invert_the_dynamics_2(k1, k2, k3, z4):
    phi = roll_from_acc(k1, k2, k3, z4)
    theta = pitch_from_acc(k1, k2, k3, z4)
    psi = yaw_from_z4(z4)
    T = thrust_from_acc(k1, k2, k3)
    # (2): xi_ddot + g e_z = R_WB e_z T must give back k.
    k = rotation_eq_1(phi, theta, psi) @ np.array([0.0, 0.0, T])
    np.testing.assert_allclose(k, [k1, k2, k3], atol=1e-9 * max(1.0, T))
    assert abs(z4_from_yaw(psi) - z4) <= 1e-9 * max(1.0, z4 * z4)


@settings(max_examples=3000, deadline=None)
@given(acc, acc, k3s, z4s)
def test_proposition_2_1_angles_bounded_by_eps(k1, k2, k3, z4):
    eps = angle_bound(k1, k2, k3)
    assert abs(roll_from_acc(k1, k2, k3, z4)) <= eps + 1e-12
    assert abs(pitch_from_acc(k1, k2, k3, z4)) <= eps + 1e-12
    # (12) and (14) are the same angle.
    assert math.isclose(math.asin(math.sqrt((k1**2 + k2**2) / (k1**2 + k2**2 + k3**2))), eps, abs_tol=1e-9)


@settings(max_examples=2000, deadline=None)
@given(acc.filter(lambda v: abs(v) > 1e-3), acc.filter(lambda v: abs(v) > 1e-3), k3s)
def test_remark_3_bound_is_reached_at_the_z4_of_eq_17(k1, k2, k3):
    eps = angle_bound(k1, k2, k3)
    for z in z4_roll_extremal(k1, k2):
        assert abs(k1 * z * z - 2 * k2 * z - k1) <= 1e-9 * max(1.0, z * z * abs(k1))
        assert math.isclose(abs(roll_from_acc(k1, k2, k3, z)), eps, rel_tol=1e-7, abs_tol=1e-10)
    for z in z4_pitch_extremal(k1, k2):
        assert math.isclose(abs(pitch_from_acc(k1, k2, k3, z)), eps, rel_tol=1e-7, abs_tol=1e-10)


def test_illustrative_example_15():
    """The paper's eq. (15) trajectories stay within eps for yaw sweeping the circle (Figure 2)."""
    t = np.linspace(0, 20, 2001)
    worst = 0.0
    for ti in t:
        k = (2 * math.sin(ti), math.sin(2 * ti), 0.5 * math.sin(0.5 * ti) + G)
        eps = angle_bound(*k)
        for psi in np.linspace(-3.1, 3.1, 25):
            z4 = z4_from_yaw(psi)
            worst = max(worst, abs(roll_from_acc(*k, z4)) - eps, abs(pitch_from_acc(*k, z4)) - eps)
    assert worst <= 1e-12
