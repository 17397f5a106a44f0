"""Small frozen value types that cross module boundaries inside the ground station.

SI units, paper conventions: world z-up, body FLU, angles (roll phi, pitch theta, yaw psi) as in
eq. (1) of the paper (positive pitch = nose down). Frames are named in the fields.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class RefSample:
    """Reference flat output at one time: position, velocity, acceleration in the world frame."""

    p_W: Vec3  # m
    v_W: Vec3  # m/s
    a_W: Vec3  # m/s^2


@dataclass(frozen=True, slots=True)
class VehicleState:
    """What the vehicle reports (estimate, not truth), converted to the paper's conventions."""

    t_s: float  # s, vehicle time of the estimate
    p_W: Vec3  # m
    v_W: Vec3  # m/s
    roll: float  # rad, phi
    pitch: float  # rad, theta (positive = nose down)
    yaw: float  # rad, psi (positive = counter-clockwise seen from above)
