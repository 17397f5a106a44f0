"""Named vehicle profiles: what the 16-bit thrust means on each vehicle, and its nominal mass.

Both sides need this: the ground station turns a normalized thrust T [m/s^2] into thrust16 with the
mapping of the profile its mission names; the emulator (firmware_sim/profiles.py) builds its physics
from the same name. Only the wire meaning and the mass live here; the physics (inertia, motor lag,
battery, drag) is the emulator's.

- ``paper-2017``: the paper's vehicle (Crazyflie 2.0 with Loco deck, 2017 firmware): the Förster 2015
  thrust polynomial per motor (0.1597 N at 65535), 31.66 g, so T_limit = 20.18 m/s^2 (eq. 4).
- ``cf21plus``: today's Crazyflie 2.1+ with the default firmware build (crazyflie-firmware at commit
  2a18fc29, src/drivers/src/motors.c about lines 180-217, CONFIG_ENABLE_THRUST_BAT_COMPENSATED with
  CRAZYFLIE_21_PLUS): thrust16 is a force command, linear, 65535 = 0.12 N per motor, the battery
  voltage compensated by the firmware; mass 31.8 g (drone-models 0.1.0, data/params.toml, cf2x_P250),
  so T_limit = 4 * 0.12 / 0.0318 = 15.09 m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocols.thrust import DEFAULT_MASS_KG, THRUST16_MAX, ThrustCurve

DEFAULT_PROFILE = "paper-2017"


@dataclass(frozen=True)
class ThrustProfile:
    """The wire meaning of thrust16 for one vehicle profile."""

    name: str
    mass_kg: float  # kg: nominal take-off mass (battery and Loco deck included)
    full_force_n: float | None  # N per motor at 65535 for a linear force command; None = Förster polynomial
    battery_compensated: bool  # the firmware scales the motor duty by the battery voltage (motors.c)
    description: str

    def curve(self, mass_kg: float | None = None) -> ThrustCurve:
        """The thrust16 mapping of this profile for a vehicle of mass_kg (default: the profile's)."""
        return ThrustCurve(self.mass_kg if mass_kg is None else mass_kg, full_force_n=self.full_force_n)

    def t_max_m_s2(self, mass_kg: float | None = None) -> float:
        """Normalized thrust at 65535 [m/s^2]: the most the profile's motors can be asked for (eq. 4)."""
        return self.curve(mass_kg).normalized_thrust(THRUST16_MAX)


PROFILES: dict[str, ThrustProfile] = {
    "paper-2017": ThrustProfile(
        "paper-2017", DEFAULT_MASS_KG, None, False,
        "the paper's 2017 vehicle: Förster 2015 thrust curve, 31.66 g, no battery compensation",
    ),
    "cf21plus": ThrustProfile(
        "cf21plus", 0.0318, 0.12, True,
        "Crazyflie 2.1+ with today's firmware: linear force command 0.12 N per motor at 65535, "
        "battery compensated, 31.8 g",
    ),
}


class UnknownProfileError(ValueError):
    """A profile name that is not in PROFILES."""


def profile_names() -> tuple[str, ...]:
    """The known profile names, sorted."""
    return tuple(sorted(PROFILES))


def get_profile(name: str) -> ThrustProfile:
    """The profile called name; UnknownProfileError naming the choices otherwise."""
    try:
        return PROFILES[name]
    except (KeyError, TypeError):
        raise UnknownProfileError(
            f"vehicle profile {name!r} is unknown; choose one of {', '.join(profile_names())}"
        ) from None


def check_mass(mass_kg: float) -> float:
    """A positive finite mass [kg] or ValueError."""
    if not (isinstance(mass_kg, (int, float)) and math.isfinite(mass_kg) and mass_kg > 0.0):
        raise ValueError(f"mass {mass_kg!r} kg must be a positive finite number")
    return float(mass_kg)
