"""Telemetry field conversions: known cases and round trips."""

import math

from hypothesis import given
from hypothesis import strategies as st

from protocols.frames import euler_zyx_to_quat_wxyz
from protocols.vehicle_telemetry import (
    attitude_fields,
    attitude_quaternion_fields,
    local_position_ned_fields,
    paper_state_from_attitude,
    q_world_from_attitude_quaternion,
    world_state_from_local_position_ned,
)

angle = st.floats(-1.2, 1.2)


def test_level_hover_is_zero_attitude():
    a = attitude_fields((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert all(abs(v) < 1e-12 for v in a)


def test_pure_roll_keeps_sign_pitch_and_yaw_flip():
    a = attitude_fields(euler_zyx_to_quat_wxyz(0.1, 0.0, 0.0), (0.5, 0.0, 0.0))
    assert math.isclose(a.roll, 0.1)
    assert math.isclose(a.rollspeed, 0.5)
    a = attitude_fields(euler_zyx_to_quat_wxyz(0.0, 0.2, 0.0), (0.0, 0.3, 0.0))  # paper theta nose down
    assert math.isclose(a.pitch, -0.2)
    assert math.isclose(a.pitchspeed, -0.3)
    a = attitude_fields(euler_zyx_to_quat_wxyz(0.0, 0.0, math.pi / 2), (0.0, 0.0, 1.0))  # CCW 90 deg
    assert math.isclose(a.yaw, -math.pi / 2)
    assert math.isclose(a.yawspeed, -1.0)


def test_local_position_ned_known_case():
    f = local_position_ned_fields((1.0, 2.0, 3.0), (0.1, 0.2, 0.3))
    assert tuple(f) == (1.0, -2.0, -3.0, 0.1, -0.2, -0.3)


@given(angle, angle, angle, st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_round_trips(r, p, y, wx, wy, wz):
    q = euler_zyx_to_quat_wxyz(r, p, y)
    a = attitude_fields(q, (wx, wy, wz))
    (r2, p2, y2), om = paper_state_from_attitude(*a)
    assert math.isclose(r2, r, abs_tol=1e-9)
    assert math.isclose(p2, p, abs_tol=1e-9)
    assert math.isclose(y2, y, abs_tol=1e-9)
    assert all(math.isclose(u, v, abs_tol=1e-12) for u, v in zip(om, (wx, wy, wz), strict=True))
    q2 = q_world_from_attitude_quaternion(*attitude_quaternion_fields(q))
    assert all(math.isclose(u, v, abs_tol=1e-12) for u, v in zip(q2, q, strict=True))
    p_W, v_W = world_state_from_local_position_ned(*local_position_ned_fields((r, p, y), (wx, wy, wz)))
    assert p_W == (r, p, y)
    assert v_W == (wx, wy, wz)
