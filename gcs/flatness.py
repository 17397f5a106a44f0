"""Flatness maps of section 2.2: angles and thrust from the flat output's acceleration, eqs. (5)-(17).

k = (k1, k2, k3) = (x_ddot, y_ddot, z_ddot + g) is the acceleration vector of eq. (10); z4 = tan(psi/2)
is the fourth flat output of eq. (5). Scalar float math (this runs in the tracker's hot path).
"""

from __future__ import annotations

import math


def z4_from_yaw(yaw: float) -> float:
    """Fourth flat output z4 = tan(psi / 2), eq. (5). Yaw is wrapped to (-pi, pi) first."""
    psi = math.remainder(yaw, 2.0 * math.pi)
    return math.tan(0.5 * psi)


def yaw_from_z4(z4: float) -> float:
    """Yaw psi = 2 arctan(z4), eq. (8)."""
    return 2.0 * math.atan(z4)


def acc_vector(x_ddot: float, y_ddot: float, z_ddot: float, g: float) -> tuple[float, float, float]:
    """k = (x_ddot, y_ddot, z_ddot + g), eq. (10)."""
    return (x_ddot, y_ddot, z_ddot + g)


def thrust_from_acc(k1: float, k2: float, k3: float) -> float:
    """Normalized thrust T = |k|, eq. (9) (and (35a) with k = (u_x, u_y, u_z + g))."""
    return math.sqrt(k1 * k1 + k2 * k2 + k3 * k3)


def roll_from_acc(k1: float, k2: float, k3: float, z4: float) -> float:
    """Roll phi = arcsin((2 z4 k1 - (1 - z4^2) k2) / ((1 + z4^2) |k|)), eq. (6) (and (35b)).

    The argument is clamped to [-1, 1] against rounding. |k| must be > 0.
    """
    s = (2.0 * z4 * k1 - (1.0 - z4 * z4) * k2) / ((1.0 + z4 * z4) * thrust_from_acc(k1, k2, k3))
    return math.asin(max(-1.0, min(1.0, s)))


def pitch_from_acc(k1: float, k2: float, k3: float, z4: float) -> float:
    """Pitch theta = arctan(((1 - z4^2) k1 + 2 z4 k2) / ((1 + z4^2) k3)), eq. (7) (and (35c)).

    Needs k3 > 0 (the vehicle is not upside down); the tracker guarantees it through u_z > -g.
    """
    return math.atan(((1.0 - z4 * z4) * k1 + 2.0 * z4 * k2) / ((1.0 + z4 * z4) * k3))


def angle_bound(k1: float, k2: float, k3: float) -> float:
    """Angle boundary eps(k) = arcsin(sqrt((k1^2 + k2^2) / |k|^2)), eq. (12); equals arctan(|k_xy| / |k3|), eq. (14)."""
    return math.atan2(math.hypot(k1, k2), abs(k3))


def z4_roll_extremal(k1: float, k2: float) -> tuple[float, float]:
    """Roots of k1 z^2 - 2 k2 z - k1 = 0, eq. (17): the z4 values where |phi| = eps (Remark 3).

    For k1 = 0 the equation degenerates to z = 0 (and z -> infinity).
    """
    if k1 == 0.0:
        return (0.0, math.inf)
    r = math.hypot(k1, k2)
    return ((k2 + r) / k1, (k2 - r) / k1)


def z4_pitch_extremal(k1: float, k2: float) -> tuple[float, float]:
    """Roots of k2 z^2 + 2 k1 z - k2 = 0, eq. (17): the z4 values where |theta| = eps (Remark 3)."""
    if k2 == 0.0:
        return (0.0, math.inf)
    r = math.hypot(k1, k2)
    return ((-k1 + r) / k2, (-k1 - r) / k2)
