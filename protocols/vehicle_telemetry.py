"""Vehicle state (world z-up, body FLU, SI) <-> the MAVLink telemetry fields (NED / FRD).

Used by the emulator to fill ATTITUDE, ATTITUDE_QUATERNION and LOCAL_POSITION_NED, and by the ground
station to read them back. Every conversion goes through protocols.frames.
"""

from __future__ import annotations

from typing import NamedTuple

from protocols.frames import (
    Quat,
    Vec3,
    flu_to_frd,
    frd_to_flu,
    mavlink_euler_to_paper,
    ned_to_world,
    paper_euler_to_mavlink,
    quat_ned_to_world,
    quat_world_to_ned,
    quat_wxyz_to_euler_zyx,
    world_to_ned,
)


class AttitudeFields(NamedTuple):
    """MAVLink ATTITUDE: ZYX Euler of body FRD -> NED [rad], body FRD rates [rad/s]."""

    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float


class LocalPositionNedFields(NamedTuple):
    """MAVLink LOCAL_POSITION_NED [m, m/s]."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float


def attitude_fields(q_wxyz_WB: Quat, omega_B_flu: Vec3) -> AttitudeFields:
    """Body FLU -> world z-up attitude and body rates -> ATTITUDE fields (roll = phi, pitch = -theta, yaw = -psi)."""
    phi, theta, psi = quat_wxyz_to_euler_zyx(q_wxyz_WB)
    r, p, y = paper_euler_to_mavlink(phi, theta, psi)
    wx, wy, wz = flu_to_frd(omega_B_flu)
    return AttitudeFields(r, p, y, wx, wy, wz)


def attitude_quaternion_fields(q_wxyz_WB: Quat) -> Quat:
    """ATTITUDE_QUATERNION (q1..q4 = w, x, y, z of body FRD -> NED)."""
    return quat_world_to_ned(q_wxyz_WB)


def local_position_ned_fields(p_W: Vec3, v_W: Vec3) -> LocalPositionNedFields:
    """World z-up position and velocity -> LOCAL_POSITION_NED fields."""
    return LocalPositionNedFields(*world_to_ned(p_W), *world_to_ned(v_W))


def paper_state_from_attitude(
    roll: float, pitch: float, yaw: float, rollspeed: float, pitchspeed: float, yawspeed: float
) -> tuple[Vec3, Vec3]:
    """ATTITUDE fields -> ((phi, theta, psi) [rad], omega_B FLU [rad/s]); the inverse of attitude_fields."""
    return mavlink_euler_to_paper(roll, pitch, yaw), frd_to_flu((rollspeed, pitchspeed, yawspeed))


def world_state_from_local_position_ned(
    x: float, y: float, z: float, vx: float, vy: float, vz: float
) -> tuple[Vec3, Vec3]:
    """LOCAL_POSITION_NED fields -> (p_W, v_W), world z-up."""
    return ned_to_world((x, y, z)), ned_to_world((vx, vy, vz))


def q_world_from_attitude_quaternion(q1: float, q2: float, q3: float, q4: float) -> Quat:
    """ATTITUDE_QUATERNION -> body FLU -> world z-up quaternion (w, x, y, z)."""
    return quat_ned_to_world((q1, q2, q3, q4))
