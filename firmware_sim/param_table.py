"""The MAVLink parameter table: PID gains and Loco noise levels, by name (at most 16 characters).

All parameters are MAV_PARAM_TYPE_REAL32. Names and units:

    ATT_{RLL,PIT,YAW}_{KP,KI,KD,ILIM}   attitude PID: (deg/s)/deg, (deg/s)/(deg s), (deg/s)/(deg/s), deg s
    RATE_{RLL,PIT,YAW}_{KP,KI,KD,ILIM}  rate PID: PWM/(deg/s), PWM/(deg/s s), PWM/(deg/s^2), deg/s s
    LOCO_RNG_STD                        m: std dev of the Gaussian noise on each TWR range
    LOCO_OUTL_PROB                      1: probability that one range is an outlier
    IMU_GYRO_STD                        deg/s: white noise on each 1 kHz gyro sample (Loco sensing)
    IMU_ACC_STD                         m/s^2: white noise on each accelerometer sample (Loco sensing)

Setting a gain makes a new PidGains (frozen) and hands it to the vehicle; the controller's state is kept.
"""

from __future__ import annotations

import math
from dataclasses import replace

from firmware_sim.vehicle import Vehicle

_AXES = (("ATT_RLL", "roll"), ("ATT_PIT", "pitch"), ("ATT_YAW", "yaw"),
         ("RATE_RLL", "roll_rate"), ("RATE_PIT", "pitch_rate"), ("RATE_YAW", "yaw_rate"))
_TERMS = (("KP", "kp"), ("KI", "ki"), ("KD", "kd"), ("ILIM", "i_limit"))
_LOCO = (("LOCO_RNG_STD", "range_noise_std_m", 0.0, 10.0), ("LOCO_OUTL_PROB", "outlier_prob", 0.0, 1.0))
_IMU = (("IMU_GYRO_STD", "gyro_noise_std_deg_s", 0.0, 100.0), ("IMU_ACC_STD", "accel_noise_std_m_s2", 0.0, 10.0))


class ParamTable:
    """Name <-> value view of one vehicle's tunable parameters."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.names: list[str] = (
            [f"{a}_{t}" for a, _ in _AXES for t, _ in _TERMS] + [n for n, *_ in _LOCO] + [n for n, *_ in _IMU]
        )
        self._index = {n: i for i, n in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int | None:
        """Index of a name, or None."""
        return self._index.get(name)

    def get(self, name: str) -> float:
        """Current value (KeyError for an unknown name)."""
        if name not in self._index:
            raise KeyError(name)
        for prefix, field in _AXES:
            for suffix, attr in _TERMS:
                if name == f"{prefix}_{suffix}":
                    return float(getattr(getattr(self.vehicle.gains, field), attr))
        for n, attr, _lo, _hi in _LOCO:
            if name == n:
                return float(getattr(self.vehicle.loco.params, attr))
        for n, attr, _lo, _hi in _IMU:
            if name == n:
                return float(getattr(self.vehicle.config.estimator, attr))
        raise KeyError(name)

    def set(self, name: str, value: float) -> bool:
        """Set a value; False (and nothing changed) for an unknown name or an invalid value."""
        if name not in self._index or not math.isfinite(value):
            return False
        for prefix, field in _AXES:
            for suffix, attr in _TERMS:
                if name == f"{prefix}_{suffix}":
                    if value < 0.0:
                        return False
                    g = self.vehicle.gains
                    axis = replace(getattr(g, field), **{attr: float(value)})
                    self.vehicle.set_gains(replace(g, **{field: axis}))
                    return True
        for n, attr, lo, hi in _LOCO:
            if name == n:
                if not lo <= value <= hi:
                    return False
                p = self.vehicle.loco.params
                std = float(value) if attr == "range_noise_std_m" else p.range_noise_std_m
                prob = float(value) if attr == "outlier_prob" else p.outlier_prob
                self.vehicle.set_loco_noise(std, prob)
                return True
        for n, attr, lo, hi in _IMU:
            if name == n:
                if not lo <= value <= hi:
                    return False
                self.vehicle.set_imu_noise(**{attr: float(value)})
                return True
        return False
