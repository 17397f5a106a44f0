"""The attitude setpoint on the wire: SET_ATTITUDE_TARGET <-> the firmware's RPYT setpoint.

Ground station side: paper angles (phi_r, theta_r), the measured yaw psi, a yaw rate [rad/s, CCW
about world z-up] and a 16-bit thrust become the MAVLink fields (attitude quaternion body FRD -> NED,
body yaw rate FRD, thrust 0..1 = thrust16 / 65535).

Vehicle side: the same fields become the Crazyflie commander's setpoint in firmware units
(docs/frames.md): roll_deg (positive = right side down), pitch_deg in the firmware's legacy sign
(positive = nose up, i.e. minus the paper's theta), yaw_rate_deg_s (positive = counter-clockwise seen
from above, the firmware's internal sign after its RPYT input inversion) and thrust16.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocols.frames import (
    Quat,
    euler_zyx_to_quat_wxyz,
    paper_euler_to_mavlink,
    quat_wxyz_to_euler_zyx,
)
from protocols.thrust import THRUST16_MAX

# ATTITUDE_TARGET_TYPEMASK (common.xml): ignore body roll rate (1) and pitch rate (2); use attitude,
# body yaw rate and throttle.
TYPE_MASK_ATTITUDE_YAWRATE = 1 | 2


@dataclass(frozen=True)
class AttitudeTargetFields:
    """The SET_ATTITUDE_TARGET fields we use, in MAVLink's own frames and units."""

    q_wxyz_ned: Quat  # body FRD -> NED
    body_yaw_rate_rad_s: float  # FRD: positive = nose right (clockwise from above)
    thrust01: float  # 0..1 = thrust16 / 65535
    type_mask: int = TYPE_MASK_ATTITUDE_YAWRATE


@dataclass(frozen=True)
class FirmwareSetpoint:
    """The Crazyflie commander's attitude setpoint in firmware units and signs."""

    roll_deg: float  # positive = right side down
    pitch_deg: float  # legacy sign: positive = nose up
    yaw_rate_deg_s: float  # positive = counter-clockwise seen from above
    thrust16: int  # 0..65535


def encode_attitude_target(
    roll_rad: float, pitch_rad: float, yaw_rad: float, yaw_rate_rad_s: float, thrust16: int
) -> AttitudeTargetFields:
    """Paper-convention command -> SET_ATTITUDE_TARGET fields.

    roll_rad, pitch_rad are the paper's phi_r, theta_r (z-up world, FLU body); yaw_rad is the yaw the
    quaternion carries (the vehicle in yaw-rate mode ignores it); yaw_rate_rad_s is CCW about z-up.
    """
    for name, value in (("roll", roll_rad), ("pitch", pitch_rad), ("yaw", yaw_rad), ("yaw rate", yaw_rate_rad_s)):
        if not math.isfinite(value):
            raise ValueError(f"{name} {value!r} is not finite; refusing to encode a setpoint")
    if not 0 <= thrust16 <= THRUST16_MAX:
        raise ValueError(f"thrust16 {thrust16!r} is outside 0..{THRUST16_MAX}")
    r, p, y = paper_euler_to_mavlink(roll_rad, pitch_rad, yaw_rad)
    return AttitudeTargetFields(
        q_wxyz_ned=euler_zyx_to_quat_wxyz(r, p, y),
        body_yaw_rate_rad_s=-yaw_rate_rad_s,
        thrust01=thrust16 / THRUST16_MAX,
    )


def decode_attitude_target(q_wxyz_ned: Quat, body_yaw_rate_rad_s: float, thrust01: float) -> FirmwareSetpoint:
    """SET_ATTITUDE_TARGET fields -> firmware setpoint. Raises ValueError on non-finite or out-of-range fields."""
    if not all(math.isfinite(v) for v in (*q_wxyz_ned, body_yaw_rate_rad_s, thrust01)):
        raise ValueError("SET_ATTITUDE_TARGET has a non-finite field")
    if not -1e-6 <= thrust01 <= 1.0 + 1e-6:
        raise ValueError(f"SET_ATTITUDE_TARGET thrust {thrust01!r} is outside 0..1")
    roll_ned, pitch_ned, _yaw_ned = quat_wxyz_to_euler_zyx(q_wxyz_ned)
    return FirmwareSetpoint(
        roll_deg=math.degrees(roll_ned),
        # MAVLink pitch is positive nose up, like the firmware's legacy pitch.
        pitch_deg=math.degrees(pitch_ned),
        yaw_rate_deg_s=-math.degrees(body_yaw_rate_rad_s),
        thrust16=min(THRUST16_MAX, max(0, round(thrust01 * THRUST16_MAX))),
    )
