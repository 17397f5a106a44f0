"""The meaning of the Crazyflie's 16-bit thrust command.

Per motor, the force produced by command c in 0..65535 follows the Förster 2015 identification
(crazyflie-facts.md):  F(c) [N] = A c^2 + B c + C. The four motors get the same c in hover, so the
normalized thrust of eq. (2) is T = 4 F(c) / m [m/s^2].

With this curve the paper's T_limit = 20.18 m/s^2 at c = 65535 corresponds to a vehicle of 31.66 g
(Crazyflie 2.x with Loco deck and battery), the default mass of the project.

Today's Crazyflie 2.1+ firmware (crazyflie-firmware 2a18fc29, src/drivers/src/motors.c, battery
compensation on) reads the 16-bit value as a force instead: F = c / 65535 * full_force_n, linear, with
full_force_n = 0.12 N per motor. ``ThrustCurve(mass, full_force_n=0.12)`` is that mapping;
protocols/vehicle_profiles.py names the mapping of each vehicle profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

THRUST16_MAX = 65535
"""Largest 16-bit thrust value on the wire."""

FORSTER_A = 2.130295e-11  # N / count^2
FORSTER_B = 1.032633e-6  # N / count
FORSTER_C = 5.484560e-4  # N
N_MOTORS = 4
DEFAULT_MASS_KG = 0.03166  # kg: reproduces T_limit = 20.18 m/s^2 with the Förster curve
G = 9.81  # m/s^2, gravity used throughout the project


def motor_force_n(thrust16: float) -> float:
    """Force of one motor [N] at 16-bit command thrust16 (Förster 2015 polynomial)."""
    return (FORSTER_A * thrust16 + FORSTER_B) * thrust16 + FORSTER_C


def linear_motor_force_n(thrust16: float, full_force_n: float) -> float:
    """Force of one motor [N] at command thrust16 when the 16-bit value is a force command (linear map)."""
    return full_force_n * thrust16 / THRUST16_MAX


def motor_command_for_force(force_n: float) -> float:
    """Inverse of motor_force_n on [0, 65535] (real-valued; below F(0) gives 0)."""
    c0 = FORSTER_C - force_n
    if c0 >= 0.0:
        return 0.0
    disc = FORSTER_B * FORSTER_B - 4.0 * FORSTER_A * c0
    # Stable root of A c^2 + B c + c0 = 0 with c0 < 0: c = -2 c0 / (B + sqrt(disc)).
    return -2.0 * c0 / (FORSTER_B + math.sqrt(disc))


@dataclass(frozen=True)
class ThrustCurve:
    """Normalized thrust T [m/s^2] <-> 16-bit command for a vehicle of mass mass_kg."""

    mass_kg: float = DEFAULT_MASS_KG  # kg
    full_force_n: float | None = None  # N per motor at 65535 for a linear (force-command) map; None: Förster

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass_kg) and self.mass_kg > 0.0):
            raise ValueError(f"vehicle mass_kg must be a positive finite number, got {self.mass_kg!r}")
        f = self.full_force_n
        if f is not None and not (math.isfinite(f) and f > 0.0):
            raise ValueError(f"full_force_n must be a positive finite force in N, got {f!r}")

    def motor_force(self, thrust16: float) -> float:
        """Force of one motor [N] at command thrust16 under this mapping."""
        if self.full_force_n is not None:
            return linear_motor_force_n(thrust16, self.full_force_n)
        return motor_force_n(thrust16)

    def normalized_thrust(self, thrust16: float) -> float:
        """T [m/s^2] produced by all four motors at command thrust16."""
        return N_MOTORS * self.motor_force(thrust16) / self.mass_kg

    def command(self, thrust_m_s2: float) -> float:
        """Real-valued 16-bit command that produces T [m/s^2] (not clamped, not rounded)."""
        force_n = thrust_m_s2 * self.mass_kg / N_MOTORS
        if self.full_force_n is not None:
            return max(0.0, force_n * THRUST16_MAX / self.full_force_n)
        return motor_command_for_force(force_n)

    def thrust16(self, thrust_m_s2: float) -> tuple[int, bool]:
        """Integer command for T, clamped to 0..65535; returns (value, clamped?)."""
        if not math.isfinite(thrust_m_s2):
            raise ValueError(f"thrust {thrust_m_s2!r} m/s^2 is not finite")
        c = self.command(thrust_m_s2)
        if c > THRUST16_MAX:
            return THRUST16_MAX, True
        if c <= 0.0:
            return 0, thrust_m_s2 < self.normalized_thrust(0.0)
        return int(c + 0.5), False

    @property
    def t_max_m_s2(self) -> float:
        """Normalized thrust at full command 65535."""
        return self.normalized_thrust(THRUST16_MAX)

    @property
    def hover_thrust16(self) -> int:
        """Command that balances gravity."""
        return self.thrust16(G)[0]
