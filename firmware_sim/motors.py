"""Four motors: 16-bit command -> steady-state thrust (Förster 2015, protocols.thrust) -> first-order lag.

The lag acts on the thrust of each motor: dF/dt = (F_cmd - F) / tau. The exact discretisation
F += (F_cmd - F) (1 - exp(-dt / tau)) is used at the 1 kHz tick. Command 0 gives zero thrust
(motors stopped); the polynomial's constant term only applies to a spinning motor.
"""

from __future__ import annotations

import math

from protocols.thrust import FORSTER_A, FORSTER_B, FORSTER_C


def command_to_force_n(c: float) -> float:
    """Steady-state thrust of one motor [N] at 16-bit command c (0 = stopped)."""
    if c <= 0:
        return 0.0
    return (FORSTER_A * c + FORSTER_B) * c + FORSTER_C


class Motors:
    """Mutable thrust state of the four motors (hot path: plain floats)."""

    __slots__ = ("alpha", "f1", "f2", "f3", "f4", "t1", "t2", "t3", "t4")

    def __init__(self, tau_s: float, dt_s: float) -> None:
        if not tau_s > 0.0:
            raise ValueError(f"motor time constant {tau_s!r} s must be > 0")
        self.alpha = 1.0 - math.exp(-dt_s / tau_s)
        self.f1 = self.f2 = self.f3 = self.f4 = 0.0  # N: current thrust
        self.t1 = self.t2 = self.t3 = self.t4 = 0.0  # N: steady-state target of the current command

    def set_commands(self, m1: int, m2: int, m3: int, m4: int) -> None:
        """New 16-bit commands (M1..M4)."""
        self.t1 = command_to_force_n(m1)
        self.t2 = command_to_force_n(m2)
        self.t3 = command_to_force_n(m3)
        self.t4 = command_to_force_n(m4)

    def set_forces(self, f: float) -> None:
        """Pin all four motors at thrust f [N] (airborne start)."""
        self.f1 = self.f2 = self.f3 = self.f4 = f
        self.t1 = self.t2 = self.t3 = self.t4 = f

    def step(self) -> None:
        """Advance the lag by one tick."""
        a = self.alpha
        self.f1 += (self.t1 - self.f1) * a
        self.f2 += (self.t2 - self.f2) * a
        self.f3 += (self.t3 - self.f3) * a
        self.f4 += (self.t4 - self.f4) * a
