"""Every row of docs/frames.md for positions, velocities, body vectors, Euler angles and quaternions.

The independent reference is the paper's rotation matrix, eq. (1), typed in entry by entry, and the
geometric meaning of each sign (right side down, nose down, counter-clockwise from above).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.frames import (
    euler_zyx_to_quat_wxyz,
    flu_to_frd,
    frd_to_flu,
    mavlink_euler_to_paper,
    ned_to_world,
    paper_euler_to_mavlink,
    quat_ned_to_world,
    quat_world_to_ned,
    quat_wxyz_to_euler_zyx,
    world_to_ned,
    wrap_pi,
)

F = np.diag([1.0, -1.0, -1.0])
DEG = math.pi / 180.0
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
tilt = st.floats(-85 * DEG, 85 * DEG, allow_nan=False)  # away from the pitch singularity
FAST = settings(max_examples=200, deadline=None)


def r_paper(phi: float, theta: float, psi: float) -> np.ndarray:
    """R from body to inertial frame, eq. (1) of the paper, entry by entry."""
    c, s = math.cos, math.sin
    return np.array(
        [
            [
                c(theta) * c(psi),
                s(phi) * s(theta) * c(psi) - c(phi) * s(psi),
                c(phi) * s(theta) * c(psi) + s(phi) * s(psi),
            ],
            [
                c(theta) * s(psi),
                s(phi) * s(theta) * s(psi) + c(phi) * c(psi),
                c(phi) * s(theta) * s(psi) - s(phi) * c(psi),
            ],
            [-s(theta), s(phi) * c(theta), c(phi) * c(theta)],
        ]
    )


def r_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), built from elementary rotations (MAVLink's ZYX convention)."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def r_of_quat(q_wxyz: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q_wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def same_rotation_quat(q1: tuple, q2: tuple) -> bool:
    """q and -q are the same rotation."""
    return min(np.abs(np.subtract(q1, q2)).max(), np.abs(np.add(q1, q2)).max()) < 1e-9


# -- position, velocity, acceleration: world z-up <-> NED ----------------------------------------
def test_position_known_case() -> None:
    # 1 m along world x (= north), 2 m along world y (= west, 2 m "left"), 3 m up.
    assert world_to_ned((1.0, 2.0, 3.0)) == (1.0, -2.0, -3.0)
    assert ned_to_world((1.0, -2.0, -3.0)) == (1.0, 2.0, 3.0)


def test_up_is_minus_down_and_gravity_points_down() -> None:
    assert world_to_ned((0.0, 0.0, -9.81)) == (0.0, 0.0, 9.81)  # gravity -g z_W is +g along NED down


@FAST
@given(vec3)
def test_world_ned_round_trip_and_matrix(p: tuple[float, float, float]) -> None:
    assert ned_to_world(world_to_ned(p)) == p
    assert world_to_ned(ned_to_world(p)) == p
    np.testing.assert_array_equal(world_to_ned(p), F @ np.array(p))


# -- body vectors and rates: FLU <-> FRD -----------------------------------------------------------
def test_body_known_case() -> None:
    assert flu_to_frd((1.0, 1.0, 1.0)) == (1.0, -1.0, -1.0)  # left -> -right, up -> -down
    # A counter-clockwise (from above) yaw rate about z-up is a negative rate about FRD z-down.
    assert flu_to_frd((0.0, 0.0, 0.5))[2] == -0.5


@FAST
@given(vec3)
def test_flu_frd_round_trip(v: tuple[float, float, float]) -> None:
    assert frd_to_flu(flu_to_frd(v)) == v
    assert flu_to_frd(frd_to_flu(v)) == v
    np.testing.assert_array_equal(flu_to_frd(v), F @ np.array(v))


# -- Euler angles: the rotation-matrix meaning ------------------------------------------------------
@FAST
@given(angle, tilt, angle)
def test_paper_eq1_is_zyx_and_f_r_f_is_the_mavlink_rotation(phi: float, theta: float, psi: float) -> None:
    R_WB = r_paper(phi, theta, psi)
    np.testing.assert_allclose(R_WB, r_zyx(phi, theta, psi), atol=1e-12)
    R_NED_FRD = r_zyx(*paper_euler_to_mavlink(phi, theta, psi))
    np.testing.assert_allclose(F @ R_WB @ F, R_NED_FRD, atol=1e-12)


@FAST
@given(angle, angle, angle)
def test_euler_mapping_round_trip(a: float, b: float, c: float) -> None:
    assert mavlink_euler_to_paper(*paper_euler_to_mavlink(a, b, c)) == (a, b, c)
    assert paper_euler_to_mavlink(*mavlink_euler_to_paper(a, b, c)) == (a, b, c)


def test_level_hover() -> None:
    assert paper_euler_to_mavlink(0.0, 0.0, 0.0) == (0.0, -0.0, -0.0)
    np.testing.assert_allclose(r_paper(0, 0, 0), np.eye(3))
    assert euler_zyx_to_quat_wxyz(0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)
    assert quat_world_to_ned((1.0, 0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0)
    # Thrust along body z-up is world z-up; in NED it is along -down.
    np.testing.assert_allclose(F @ r_paper(0, 0, 0) @ F @ np.array([0, 0, -1.0]), [0, 0, -1.0])


def test_pure_roll_right_side_down_positive_in_both() -> None:
    phi = 10 * DEG
    right_W = r_paper(phi, 0, 0) @ np.array([0, -1.0, 0])  # body right = -y in FLU
    assert right_W[2] < 0  # the right side goes down in the z-up world
    roll, pitch, yaw = paper_euler_to_mavlink(phi, 0.0, 0.0)
    assert (roll, pitch, yaw) == pytest.approx((phi, 0.0, 0.0))
    right_NED = r_zyx(roll, pitch, yaw) @ np.array([0, 1.0, 0])  # body right = +y in FRD
    assert right_NED[2] > 0  # ... and down is +z in NED
    # Positive roll tilts the thrust toward -y_W (the right), i.e. toward +east.
    thrust_W = r_paper(phi, 0, 0) @ np.array([0, 0, 1.0])
    assert thrust_W[1] < 0


def test_pure_pitch_paper_positive_is_nose_down_is_mavlink_negative() -> None:
    theta = 10 * DEG
    nose_W = r_paper(0, theta, 0) @ np.array([1.0, 0, 0])
    assert nose_W[2] < 0  # nose down
    thrust_W = r_paper(0, theta, 0) @ np.array([0, 0, 1.0])
    assert thrust_W[0] > 0  # accelerates along +x, as section 2 of the paper says
    roll, pitch, yaw = paper_euler_to_mavlink(0.0, theta, 0.0)
    assert pitch == -theta < 0
    nose_NED = r_zyx(roll, pitch, yaw) @ np.array([1.0, 0, 0])
    assert nose_NED[2] > 0  # MAVLink negative pitch = nose toward +down = nose down
    q = euler_zyx_to_quat_wxyz(roll, pitch, yaw)
    assert quat_wxyz_to_euler_zyx(q)[1] == pytest.approx(-theta)


def test_yaw_90_ccw_is_mavlink_minus_90() -> None:
    psi = 90 * DEG
    nose_W = r_paper(0, 0, psi) @ np.array([1.0, 0, 0])
    np.testing.assert_allclose(nose_W, [0, 1, 0], atol=1e-12)  # nose to world +y: counter-clockwise
    roll, pitch, yaw = paper_euler_to_mavlink(0.0, 0.0, psi)
    assert yaw == pytest.approx(-90 * DEG)
    nose_NED = r_zyx(roll, pitch, yaw) @ np.array([1.0, 0, 0])
    np.testing.assert_allclose(nose_NED, world_to_ned(tuple(nose_W)), atol=1e-12)  # same physical direction
    np.testing.assert_allclose(nose_NED, [0, -1, 0], atol=1e-12)  # i.e. west, heading 270 = -90 deg
    q_ned = quat_world_to_ned(euler_zyx_to_quat_wxyz(0.0, 0.0, psi))
    assert quat_wxyz_to_euler_zyx(q_ned)[2] == pytest.approx(-90 * DEG)


# -- quaternions -------------------------------------------------------------------------------------
@FAST
@given(angle, tilt, angle)
def test_quat_euler_round_trip_and_matrix(roll: float, pitch: float, yaw: float) -> None:
    q = euler_zyx_to_quat_wxyz(roll, pitch, yaw)
    assert math.isclose(sum(v * v for v in q), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(r_of_quat(q), r_zyx(roll, pitch, yaw), atol=1e-12)
    r2, p2, y2 = quat_wxyz_to_euler_zyx(q)
    assert wrap_pi(r2 - roll) == pytest.approx(0.0, abs=1e-9)
    assert p2 == pytest.approx(pitch, abs=1e-9)
    assert wrap_pi(y2 - yaw) == pytest.approx(0.0, abs=1e-9)


@FAST
@given(angle, tilt, angle)
def test_quat_world_to_ned_is_f_r_f_and_matches_the_euler_mapping(phi: float, theta: float, psi: float) -> None:
    q_WB = euler_zyx_to_quat_wxyz(phi, theta, psi)
    q_NED = quat_world_to_ned(q_WB)
    np.testing.assert_allclose(r_of_quat(q_NED), F @ r_paper(phi, theta, psi) @ F, atol=1e-12)
    assert same_rotation_quat(q_NED, euler_zyx_to_quat_wxyz(*paper_euler_to_mavlink(phi, theta, psi)))
    assert quat_ned_to_world(q_NED) == q_WB
    roll, pitch, yaw = quat_wxyz_to_euler_zyx(q_NED)
    assert wrap_pi(roll - phi) == pytest.approx(0.0, abs=1e-9)  # roll = +-pi are the same angle
    assert pitch == pytest.approx(-theta, abs=1e-9)
    assert wrap_pi(yaw + psi) == pytest.approx(0.0, abs=1e-9)


@FAST
@given(st.tuples(finite, finite, finite, finite).filter(lambda q: sum(v * v for v in q) > 1e-6))
def test_quat_to_euler_normalizes(q: tuple[float, float, float, float]) -> None:
    """Any non-zero quaternion gives Euler angles of its own rotation (compared as matrices: at
    pitch = +-90 deg the angles are not unique)."""
    n = math.sqrt(sum(v * v for v in q))
    roll, pitch, yaw = quat_wxyz_to_euler_zyx(q)
    assert -math.pi <= roll <= math.pi
    assert -math.pi / 2 <= pitch <= math.pi / 2
    assert -math.pi <= yaw <= math.pi
    np.testing.assert_allclose(r_zyx(roll, pitch, yaw), r_of_quat(tuple(v / n for v in q)), atol=1e-5)


@pytest.mark.parametrize(
    "q",
    [(0.0, 1.0, 0.0, 1.0), (1.0, 0.0, 1.0, 0.0), (0.0, 1.0, 0.0, -1.0), (1.0, 0.3, -1.0, 0.3), (1.0, 0.0, -1.0, 0.0)],
)
def test_gimbal_lock_still_gives_the_rotation(q: tuple[float, float, float, float]) -> None:
    n = math.sqrt(sum(v * v for v in q))
    roll, pitch, yaw = quat_wxyz_to_euler_zyx(q)
    assert abs(pitch) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(r_zyx(roll, pitch, yaw), r_of_quat(tuple(v / n for v in q)), atol=1e-9)


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0.0, 0.0, 0.0)])
def test_bad_quaternion_is_rejected(q: tuple[float, float, float, float]) -> None:
    with pytest.raises(ValueError, match="not a finite non-zero quaternion"):
        quat_wxyz_to_euler_zyx(q)


@FAST
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_pi(a: float) -> None:
    w = wrap_pi(a)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_wrap_pi_known() -> None:
    assert wrap_pi(math.pi) == pytest.approx(-math.pi)
    assert wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_pi(-math.pi / 2) == pytest.approx(-math.pi / 2)
