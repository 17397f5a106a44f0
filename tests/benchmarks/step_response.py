"""The 5 deg roll step of a hovering emulated vehicle, and its figures (shared by the emulator benchmarks).

Run high up (z = 50 m): 8 s at 5 deg without tilt compensation sinks about 1.2 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.vehicle import Vehicle, quat_to_firmware_euler_deg
from protocols.setpoint import FirmwareSetpoint

STEP_DEG = 5.0


@dataclass(frozen=True)
class StepFigures:
    rise_s: float  # 10-90 %
    peak_deg: float
    t_peak_s: float
    overshoot_pct: float
    settle_5pct_s: float  # nan when it never stays inside the band
    settle_2pct_s: float
    final_deg: float  # at 8 s


def roll_step(v: Vehicle, hover16: int, seconds: float = 8.0) -> StepFigures:
    """Hover 0.5 s at hover16, then command roll = 5 deg for `seconds`, sampling the true roll at 1 kHz."""
    for _ in range(50):
        v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, hover16))
        v.step(10)
    n = round(seconds * 1000)
    t, r = np.arange(1, n + 1) / 1000.0, np.empty(n)
    for k in range(n):
        v.submit_setpoint(FirmwareSetpoint(STEP_DEG, 0.0, 0.0, hover16))
        v.step(1)
        r[k] = quat_to_firmware_euler_deg(*v.truth.q_wxyz_WB)[0]

    def settle(band: float) -> float:
        out = np.nonzero(np.abs(r - STEP_DEG) > band * STEP_DEG)[0]
        return float(t[out[-1] + 1]) if len(out) and out[-1] + 1 < n else float("nan")

    return StepFigures(
        rise_s=float(t[np.argmax(r >= 0.9 * STEP_DEG)] - t[np.argmax(r >= 0.1 * STEP_DEG)]),
        peak_deg=float(r.max()),
        t_peak_s=float(t[np.argmax(r)]),
        overshoot_pct=float(100 * (r.max() - STEP_DEG) / STEP_DEG),
        settle_5pct_s=settle(0.05),
        settle_2pct_s=settle(0.02),
        final_deg=float(r[-1]),
    )
