"""The setpoint rows of docs/frames.md: paper command -> SET_ATTITUDE_TARGET -> firmware RPYT setpoint."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.frames import quat_wxyz_to_euler_zyx
from protocols.setpoint import (
    TYPE_MASK_ATTITUDE_YAWRATE,
    AttitudeTargetFields,
    FirmwareSetpoint,
    decode_attitude_target,
    encode_attitude_target,
)
from protocols.thrust import THRUST16_MAX, ThrustCurve

DEG = math.pi / 180.0
FAST = settings(max_examples=300, deadline=None)
HOVER16 = ThrustCurve().hover_thrust16


def via_wire(f: AttitudeTargetFields, float32: bool = True) -> FirmwareSetpoint:
    """Decode what encode produced, optionally through MAVLink's float32 fields."""
    if float32:
        q = tuple(float(np.float32(v)) for v in f.q_wxyz_ned)
        return decode_attitude_target(q, float(np.float32(f.body_yaw_rate_rad_s)), float(np.float32(f.thrust01)))
    return decode_attitude_target(f.q_wxyz_ned, f.body_yaw_rate_rad_s, f.thrust01)


def test_type_mask_uses_attitude_yaw_rate_and_throttle() -> None:
    # common.xml ATTITUDE_TARGET_TYPEMASK: 1 body roll rate, 2 body pitch rate, 4 body yaw rate,
    # 64 throttle, 128 attitude. Ignored: roll and pitch rates only.
    assert TYPE_MASK_ATTITUDE_YAWRATE == 3
    assert TYPE_MASK_ATTITUDE_YAWRATE & (4 | 64 | 128) == 0
    assert encode_attitude_target(0, 0, 0, 0, 0).type_mask == 3


def test_level_hover() -> None:
    f = encode_attitude_target(0.0, 0.0, 0.0, 0.0, HOVER16)
    assert f.q_wxyz_ned == (1.0, 0.0, 0.0, 0.0)
    assert f.body_yaw_rate_rad_s == 0.0
    assert f.thrust01 == HOVER16 / THRUST16_MAX
    sp = via_wire(f)
    assert (sp.roll_deg, sp.pitch_deg, sp.yaw_rate_deg_s) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert sp.thrust16 == HOVER16


def test_pure_roll_right_side_down_positive_everywhere() -> None:
    f = encode_attitude_target(5 * DEG, 0.0, 0.0, 0.0, HOVER16)
    roll, pitch, yaw = quat_wxyz_to_euler_zyx(f.q_wxyz_ned)
    assert (roll, pitch, yaw) == pytest.approx((5 * DEG, 0.0, 0.0), abs=1e-12)
    sp = via_wire(f, float32=False)
    assert sp.roll_deg == pytest.approx(5.0, abs=1e-12)
    assert sp.pitch_deg == pytest.approx(0.0, abs=1e-12)


def test_pure_pitch_nose_down_is_negative_on_mavlink_and_in_the_firmware_legacy_sign() -> None:
    f = encode_attitude_target(0.0, 5 * DEG, 0.0, 0.0, HOVER16)  # paper theta = +5 deg: nose down
    _roll, pitch_ned, _yaw = quat_wxyz_to_euler_zyx(f.q_wxyz_ned)
    assert pitch_ned == pytest.approx(-5 * DEG, abs=1e-12)
    sp = via_wire(f, float32=False)
    assert sp.pitch_deg == pytest.approx(-5.0, abs=1e-12)  # legacy: positive = nose up
    assert sp.roll_deg == pytest.approx(0.0, abs=1e-12)


def test_yaw_90_and_yaw_rate_signs() -> None:
    f = encode_attitude_target(0.0, 0.0, 90 * DEG, 0.3, HOVER16)  # psi = +90 deg CCW, turning CCW
    assert quat_wxyz_to_euler_zyx(f.q_wxyz_ned)[2] == pytest.approx(-90 * DEG, abs=1e-12)
    assert f.body_yaw_rate_rad_s == -0.3  # FRD: positive = nose right = clockwise from above
    sp = via_wire(f, float32=False)
    assert sp.yaw_rate_deg_s == pytest.approx(math.degrees(0.3))  # firmware internal: CCW positive
    assert (sp.roll_deg, sp.pitch_deg) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_combined_known_case() -> None:
    sp = via_wire(encode_attitude_target(3 * DEG, -4 * DEG, 2.0, -0.1, 40000), float32=False)
    assert sp == FirmwareSetpoint(
        roll_deg=pytest.approx(3.0),
        pitch_deg=pytest.approx(4.0),
        yaw_rate_deg_s=pytest.approx(-math.degrees(0.1)),
        thrust16=40000,
    )


@FAST
@given(
    st.floats(-60 * DEG, 60 * DEG),
    st.floats(-60 * DEG, 60 * DEG),
    st.floats(-math.pi, math.pi),
    st.floats(-10.0, 10.0),
    st.integers(0, THRUST16_MAX),
)
def test_round_trip(roll: float, pitch: float, yaw: float, yaw_rate: float, thrust16: int) -> None:
    f = encode_attitude_target(roll, pitch, yaw, yaw_rate, thrust16)
    assert 0.0 <= f.thrust01 <= 1.0
    exact = via_wire(f, float32=False)
    assert exact.roll_deg == pytest.approx(math.degrees(roll), abs=1e-9)
    assert exact.pitch_deg == pytest.approx(-math.degrees(pitch), abs=1e-9)
    assert exact.yaw_rate_deg_s == pytest.approx(math.degrees(yaw_rate), abs=1e-12)
    assert exact.thrust16 == thrust16
    wire = via_wire(f, float32=True)  # MAVLink carries float32: angles to ~1e-4 deg, thrust16 exact
    assert wire.roll_deg == pytest.approx(math.degrees(roll), abs=1e-3)
    assert wire.pitch_deg == pytest.approx(-math.degrees(pitch), abs=1e-3)
    assert wire.yaw_rate_deg_s == pytest.approx(math.degrees(yaw_rate), rel=1e-6, abs=1e-9)
    assert wire.thrust16 == thrust16


@pytest.mark.parametrize(
    "args",
    [(math.nan, 0, 0, 0, 0), (0, math.inf, 0, 0, 0), (0, 0, -math.inf, 0, 0), (0, 0, 0, math.nan, 0)],
)
def test_encode_rejects_non_finite(args: tuple) -> None:
    with pytest.raises(ValueError, match="not finite"):
        encode_attitude_target(*args)


@pytest.mark.parametrize("thrust16", [-1, THRUST16_MAX + 1])
def test_encode_rejects_thrust16_out_of_range(thrust16: int) -> None:
    with pytest.raises(ValueError, match=r"outside 0\.\.65535"):
        encode_attitude_target(0, 0, 0, 0, thrust16)


def test_decode_rejects_bad_fields() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        decode_attitude_target((math.nan, 0, 0, 0), 0.0, 0.5)
    with pytest.raises(ValueError, match="non-finite"):
        decode_attitude_target((1, 0, 0, 0), math.inf, 0.5)
    with pytest.raises(ValueError, match=r"outside 0\.\.1"):
        decode_attitude_target((1, 0, 0, 0), 0.0, 1.5)
    with pytest.raises(ValueError, match=r"outside 0\.\.1"):
        decode_attitude_target((1, 0, 0, 0), 0.0, -0.1)
    with pytest.raises(ValueError, match="quaternion"):
        decode_attitude_target((0, 0, 0, 0), 0.0, 0.5)


def test_decode_clamps_thrust_within_tolerance() -> None:
    assert decode_attitude_target((1, 0, 0, 0), 0.0, 1.0 + 1e-7).thrust16 == THRUST16_MAX
    assert decode_attitude_target((1, 0, 0, 0), 0.0, -1e-7).thrust16 == 0
