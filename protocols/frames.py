"""Frame and angle conventions at the wire; the one place the mapping lives.

Inside the project: world frame W is z-up (gravity along -z), body frame B is x forward, y left,
z up (FLU), Euler angles are the paper's roll-pitch-yaw of eq. (1): R_WB = Rz(psi) Ry(theta) Rx(phi).
Then positive roll = right side down, positive paper pitch theta = nose down (accelerates along +x),
positive yaw = counter-clockwise seen from above.

MAVLink: local frame NED, body FRD, ZYX Euler angles. With F = diag(1, -1, -1):
    p_NED = F p_W,   v_B_FRD = F v_B_FLU,   R_NED_FRD = F R_WB F = Rz(-psi) Ry(-theta) Rx(phi).
So MAVLink roll = phi, MAVLink pitch = -theta, MAVLink yaw = -psi (docs/frames.md has the table).
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def world_to_ned(p_W: Vec3) -> Vec3:
    """World z-up (x, y, z) -> NED (x, -y, -z). Same map for velocities and accelerations."""
    return (p_W[0], -p_W[1], -p_W[2])


def ned_to_world(p_NED: Vec3) -> Vec3:
    """NED (n, e, d) -> world z-up (n, -e, -d); the map is its own inverse."""
    return (p_NED[0], -p_NED[1], -p_NED[2])


def flu_to_frd(v_FLU: Vec3) -> Vec3:
    """Body FLU -> body FRD (x, -y, -z): rates and body vectors."""
    return (v_FLU[0], -v_FLU[1], -v_FLU[2])


def frd_to_flu(v_FRD: Vec3) -> Vec3:
    """Body FRD -> body FLU; the map is its own inverse."""
    return (v_FRD[0], -v_FRD[1], -v_FRD[2])


def paper_euler_to_mavlink(roll: float, pitch: float, yaw: float) -> Vec3:
    """Paper (phi, theta, psi) in the z-up world -> MAVLink (roll, pitch, yaw) in NED/FRD [rad]."""
    return (roll, -pitch, -yaw)


def mavlink_euler_to_paper(roll: float, pitch: float, yaw: float) -> Vec3:
    """MAVLink (roll, pitch, yaw) in NED/FRD -> paper (phi, theta, psi) in the z-up world [rad]."""
    return (roll, -pitch, -yaw)


def euler_zyx_to_quat_wxyz(roll: float, pitch: float, yaw: float) -> Quat:
    """Quaternion (w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll); works in either frame pair."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_wxyz_to_euler_zyx(q_wxyz: Quat) -> Vec3:
    """(roll, pitch, yaw) of a unit quaternion (w, x, y, z), ZYX convention; pitch clamped to +-pi/2."""
    w, x, y, z = q_wxyz
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"quaternion {q_wxyz!r} is not a finite non-zero quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    if abs(s) >= 1.0 - 1e-12:
        # Gimbal lock (pitch = +-90 deg): only yaw -+ roll is defined and both atan2 below would read
        # (0, 0); put it all in yaw so the angles still give this rotation.
        return (0.0, math.copysign(0.5 * math.pi, s), wrap_pi(-math.copysign(2.0, s) * math.atan2(x, w)))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def quat_world_to_ned(q_wxyz_WB: Quat) -> Quat:
    """Attitude quaternion body(FLU)->world(z-up) as body(FRD)->NED: conjugation by F = Rx(pi).

    F R F for a rotation R = (w, v) is (w, F v) with F v = (x, -y, -z).
    """
    w, x, y, z = q_wxyz_WB
    return (w, x, -y, -z)


def quat_ned_to_world(q_wxyz_NED: Quat) -> Quat:
    """Inverse of quat_world_to_ned (the same map)."""
    w, x, y, z = q_wxyz_NED
    return (w, x, -y, -z)


def wrap_pi(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
