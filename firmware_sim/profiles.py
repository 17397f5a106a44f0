"""The emulator's physics per named vehicle profile (the wire meaning of thrust16 is protocols/vehicle_profiles.py).

Sources (docs/firmware_sim.md, "Vehicle profiles", has the table):
- ``paper-2017``: the model the emulator always had (Förster 2015 curve and inertia, 31.66 g, motor lag
  30 ms, yaw torque 0.005964552 m per N from FW platform_defaults.h), ideal battery, no drag.
- ``cf21plus``: identified Crazyflie 2.x parameters of drone-models 0.1.0 (PyPI; utiasDSL, file
  drone_models/data/params.toml, configuration cf2x_P250: "plus" propellers, 250 mAh battery): mass
  31.8 g, inertia diag(16.8, 16.8, 29.8) e-6 kg m^2, arm 0.03253 m per axis (0.046 m on the diagonal),
  thrust-to-torque 0.0069929 m (equal to THRUST2TORQUE of platform_defaults_cf2.h at crazyflie-firmware
  2a18fc29, about line 75), linear drag 0.0135 N/(m/s) (drag_matrix, x and y), thrust time constant
  1 / 7.94 s = 126 ms (thrust_dyn_coef), thrust versus motor voltage vmotor2thrust; today's firmware
  mapping (motors.c, 65535 = 0.12 N per motor, battery compensated) and a 250 mAh 1S LiPo.
"""

from __future__ import annotations

from dataclasses import replace

from firmware_sim.battery import BatteryParams
from firmware_sim.motors import MotorModel
from firmware_sim.params import VehicleParams
from protocols.vehicle_profiles import get_profile, profile_names

# drone-models 0.1.0, data/params.toml [cf2x_P250] vmotor2thrust: thrust [N] per motor vs motor volts
# (coefficients of v^0 .. v^3).
CF2X_P250_VMOTOR_TO_THRUST = (-0.02476537915958403, 0.06523793527519485, -0.026792504967750107, 0.006776789303971145)
CF2X_P250_THRUST_DYN_COEF = 7.9435775497736785  # 1/s: first-order thrust dynamics (drone-models cf2x_P250)
CF2X_P250_DRAG_XY = 0.01351483  # N/(m/s): linear drag, body x and y (drone-models cf2x_P250 drag_matrix)


def _cf21plus() -> VehicleParams:
    wire = get_profile("cf21plus")
    return VehicleParams(
        mass_kg=wire.mass_kg,
        ixx_kg_m2=16.8e-6,
        iyy_kg_m2=16.8e-6,
        izz_kg_m2=29.8e-6,
        arm_m=0.046,
        torque_to_thrust_m=0.0069929,
        motor_tau_s=1.0 / CF2X_P250_THRUST_DYN_COEF,
        linear_drag_n_s_m=CF2X_P250_DRAG_XY,
        profile="cf21plus",
        motor=MotorModel(full_force_n=wire.full_force_n, compensated=wire.battery_compensated,
                         vmotor_to_thrust=CF2X_P250_VMOTOR_TO_THRUST),
        battery=BatteryParams(model="lipo"),
    )


def vehicle_params(name: str) -> VehicleParams:
    """The VehicleParams of profile ``name`` (UnknownProfileError, a ValueError, naming the choices)."""
    get_profile(name)
    if name == "cf21plus":
        return _cf21plus()
    return VehicleParams(profile="paper-2017")


def with_options(
    vp: VehicleParams, *, battery: str | None = None, compensated: bool | None = None,
    charge: float | None = None, mass_kg: float | None = None, ground_effect: bool | None = None,
    motor_gains: tuple[float, float, float, float] | None = None, drag: float | None = None,
) -> VehicleParams:
    """A profile's parameters with command-line overrides (None = keep the profile's)."""
    b = vp.battery
    if battery is not None:
        b = replace(b, model=battery)
    if charge is not None:
        b = replace(b, initial_charge=charge)
    out = replace(vp, battery=b)
    if compensated is not None:
        out = replace(out, motor=replace(out.motor, compensated=compensated))
    if mass_kg is not None:
        out = replace(out, mass_kg=mass_kg)
    if ground_effect is not None:
        out = replace(out, ground_effect=ground_effect)
    if motor_gains is not None:
        if len(motor_gains) != 4 or not all(0.5 <= g <= 1.5 for g in motor_gains):
            raise ValueError(f"motor gains {motor_gains!r} must be four factors 0.5..1.5 (M1..M4)")
        out = replace(out, motor_gains=tuple(motor_gains))
    if drag is not None:
        if not 0.0 <= drag <= 1.0:
            raise ValueError(f"linear drag {drag!r} N/(m/s) must be 0..1")
        out = replace(out, linear_drag_n_s_m=drag)
    return out


__all__ = ["profile_names", "vehicle_params", "with_options"]
