"""Helpers shared by the emulator tests (imported by module name: pytest puts this folder on sys.path)."""

import numpy as np

from firmware_sim.params import SimConfig
from firmware_sim.vehicle import Vehicle, quat_to_firmware_euler_deg
from protocols.setpoint import FirmwareSetpoint
from protocols.thrust import ThrustCurve

HOVER16 = ThrustCurve().hover_thrust16


def make_vehicle(seed: int = 0, **cfg) -> Vehicle:
    return Vehicle(SimConfig(**cfg), np.random.default_rng(seed))


def hovering(seed: int = 0, z: float = 1.0, **cfg) -> Vehicle:
    """Airborne at (0, 0, z), unlocked, 0.5 s of hover setpoints at 100 Hz."""
    cfg.setdefault("sensing", "perfect")
    v = make_vehicle(seed, start="airborne", start_position_m=(0.0, 0.0, z), **cfg)
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(10)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.5)
    return v


def fly(v: Vehicle, sp: FirmwareSetpoint, seconds: float, every_ticks: int = 10) -> None:
    """Send sp every `every_ticks` ms for `seconds` of simulated time."""
    for _ in range(round(seconds * 1000 / every_ticks)):
        v.submit_setpoint(sp)
        v.step(every_ticks)


def euler_deg(v: Vehicle) -> tuple[float, float, float]:
    """True (roll, legacy pitch, yaw) in deg."""
    return quat_to_firmware_euler_deg(*v.truth.q_wxyz_WB)


def still_loco_errors(seed: int, settle_s: float = 2.0, samples: int = 2000) -> np.ndarray:
    """A still vehicle on Loco (0.15 m ranges) at (0.4, -0.3, 1.2), zero-thrust setpoints at 100 Hz: after
    settle_s of them, the 3D estimate error |p_estimate - p_truth| [m] at each of `samples` setpoints."""
    v = make_vehicle(seed, sensing="loco", start="airborne", start_position_m=(0.4, -0.3, 1.2))
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), settle_s)
    errs = []
    for _ in range(samples):
        v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
        v.step(10)
        errs.append(np.subtract(v.estimate.p_W, v.truth.p_W))
    return np.linalg.norm(np.array(errs), axis=1)
