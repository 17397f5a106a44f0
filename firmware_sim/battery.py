"""A 1S LiPo (about 250 mAh): open-circuit voltage falling with charge, sagging under load.

    V = OCV(charge) - I R,     d(charge)/dt = -I / capacity,     I = I_base + k_I * sum_i F_i^1.5

The current follows momentum theory (rotor power grows as thrust^1.5); k_I is set so the 31.8 g
vehicle draws about 2 A in hover, which empties 250 mAh in about 7 minutes, the Crazyflie's flight
time (bitcraze.io, Crazyflie 2.1 specifications). The OCV table is a generic 1S LiPo discharge curve
(4.2 V full, 3.7 V near mid-charge, 3.0 V empty). There is no RC relaxation: the sag follows the
current at once. ``model="ideal"`` keeps a constant voltage and no drain (the paper-2017 vehicle's
default, the emulator as it was before batteries).

Values per parameter with its source are in docs/firmware_sim.md ("Vehicle profiles").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

BATTERY_MODELS = ("ideal", "lipo")

# Open-circuit voltage [V] of a 1S LiPo at charge 0.0, 0.1, ..., 1.0 (generic discharge curve).
OCV_TABLE_V = (3.00, 3.45, 3.60, 3.68, 3.74, 3.79, 3.85, 3.92, 4.00, 4.09, 4.20)


@dataclass(frozen=True)
class BatteryParams:
    """The battery of a vehicle profile."""

    model: str = "ideal"  # "ideal" (constant ideal_voltage_v, no drain) or "lipo"
    capacity_mah: float = 250.0  # mAh: Crazyflie 2.1 stock battery
    internal_resistance_ohm: float = 0.15  # ohm: cell + connector (a 0.3 V sag at a 2 A hover)
    initial_charge: float = 1.0  # 1: state of charge at boot, 0..1
    current_base_a: float = 0.1  # A: electronics, radio and Loco deck
    current_per_thrust_a: float = 21.8  # A / N^1.5: k_I, summed over the four motors (2 A hover at 31.8 g)
    ideal_voltage_v: float = 3.9  # V: the constant voltage of the "ideal" model

    def __post_init__(self) -> None:
        if self.model not in BATTERY_MODELS:
            raise ValueError(f"battery {self.model!r} must be one of {', '.join(BATTERY_MODELS)}")
        if not 0.0 <= self.initial_charge <= 1.0:
            raise ValueError(f"battery charge {self.initial_charge!r} must be 0..1")
        if not (self.capacity_mah > 0 and self.internal_resistance_ohm >= 0 and self.ideal_voltage_v > 0):
            raise ValueError("battery capacity must be > 0, resistance >= 0 and ideal voltage > 0")


def open_circuit_voltage_v(charge: float) -> float:
    """OCV [V] of the cell at state of charge 0..1 (linear between the table's points)."""
    c = min(1.0, max(0.0, charge)) * (len(OCV_TABLE_V) - 1)
    i = min(int(c), len(OCV_TABLE_V) - 2)
    return OCV_TABLE_V[i] + (c - i) * (OCV_TABLE_V[i + 1] - OCV_TABLE_V[i])


def current_a(params: BatteryParams, forces_n: tuple[float, float, float, float]) -> float:
    """Current drawn [A] at motor thrusts forces_n [N]."""
    s = 0.0
    for f in forces_n:
        if f > 0.0:
            s += f * math.sqrt(f)
    return params.current_base_a + params.current_per_thrust_a * s


class Battery:
    """Mutable charge of one battery; ``step`` drains it and returns the terminal voltage."""

    __slots__ = ("charge", "current_a", "params", "voltage_v")

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self.charge = params.initial_charge
        self.current_a = 0.0
        self.voltage_v = params.ideal_voltage_v if params.model == "ideal" else open_circuit_voltage_v(self.charge)

    @property
    def ideal(self) -> bool:
        """Constant voltage, no drain."""
        return self.params.model == "ideal"

    def step(self, forces_n: tuple[float, float, float, float], dt_s: float) -> float:
        """Draw the current of these motor thrusts for dt_s; returns the terminal voltage [V]."""
        p = self.params
        i = current_a(p, forces_n)
        self.current_a = i
        if p.model == "ideal":
            return self.voltage_v
        self.charge = max(0.0, self.charge - i * dt_s / (p.capacity_mah * 3.6))
        self.voltage_v = max(0.0, open_circuit_voltage_v(self.charge) - i * p.internal_resistance_ohm)
        return self.voltage_v

    def remaining_pct(self) -> int:
        """State of charge in percent (MAVLink battery_remaining); -1 for the ideal battery (not measured)."""
        return -1 if self.ideal else round(100.0 * self.charge)


