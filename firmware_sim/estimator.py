"""Onboard position/velocity estimator: an extended Kalman filter fusing Loco ranges with the IMU.

As in FW kalman_core: the accelerometer (specific force, body frame, averaged over the interval and
rotated by the attitude) drives a 100 Hz prediction with process noise procNoiseAcc_xy = 0.5,
procNoiseAcc_z = 1.0; each TWR range is a scalar update with h = (p - anchor) / |p - anchor| and
innovation d_meas - |p - anchor|, measurement std 0.25 m.

Simplifications (documented in docs/firmware_sim.md): the state is position and velocity in the
world frame (6 states; the firmware keeps body velocity and attitude error states too), and the
attitude is taken from the IMU attitude filter, modelled as exact. State and covariance are numpy
arrays; the filter runs at 100 Hz + one update per range, off the 1 kHz hot path.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_sim.params import EstimatorParams


class PositionEkf:
    """x = [p_W (3), v_W (3)], world z-up, SI units."""

    def __init__(
        self, params: EstimatorParams, p0_W: tuple[float, float, float], range_std_m: float, g: float
    ) -> None:
        self.params = params
        self.g = g
        self.range_var = range_std_m * range_std_m
        self.x = np.array([*p0_W, 0.0, 0.0, 0.0], dtype=float)
        self.P = np.diag([params.initial_pos_std_m**2] * 3 + [params.initial_vel_std_m_s**2] * 3)
        self.updates = 0

    def predict(self, acc_W: tuple[float, float, float], dt: float) -> None:
        """Propagate by dt [s] with the measured specific force rotated to the world frame [m/s^2]."""
        x = self.x
        ax, ay, az = acc_W[0], acc_W[1], acc_W[2] - self.g
        h = 0.5 * dt * dt
        x[0] += x[3] * dt + ax * h
        x[1] += x[4] * dt + ay * h
        x[2] += x[5] * dt + az * h
        x[3] += ax * dt
        x[4] += ay * dt
        x[5] += az * dt
        P = self.P
        # F = [[I, dt I], [0, I]]: F P F^T in blocks.
        Ppp, Ppv, Pvp, Pvv = P[:3, :3], P[:3, 3:], P[3:, :3], P[3:, 3:]
        new_pp = Ppp + dt * (Ppv + Pvp) + dt * dt * Pvv
        new_pv = Ppv + dt * Pvv
        P[:3, :3] = new_pp
        P[:3, 3:] = new_pv
        P[3:, :3] = new_pv.T
        qxy, qz = self.params.proc_noise_acc_xy, self.params.proc_noise_acc_z
        idx = np.arange(6)
        pos_xy, pos_z = (qxy * dt * dt) ** 2, (qz * dt * dt) ** 2
        vel_xy, vel_z = (qxy * dt) ** 2, (qz * dt) ** 2
        P[idx, idx] += np.array([pos_xy, pos_xy, pos_z, vel_xy, vel_xy, vel_z])

    def update_range(self, anchor_W: tuple[float, float, float], distance_m: float) -> None:
        """Scalar range update (FW mm_distance.c)."""
        x = self.x
        dx, dy, dz = x[0] - anchor_W[0], x[1] - anchor_W[1], x[2] - anchor_W[2]
        pred = math.sqrt(dx * dx + dy * dy + dz * dz)
        if pred < 1e-6:
            return
        hv = np.array([dx / pred, dy / pred, dz / pred])
        P = self.P
        PHt = P[:, :3] @ hv
        S = float(hv @ PHt[:3]) + self.range_var
        K = PHt / S
        x += K * (distance_m - pred)
        P -= np.outer(K, PHt)
        P += P.T
        P *= 0.5
        self.updates += 1

    def position(self) -> tuple[float, float, float]:
        """Estimated p_W [m]."""
        return (float(self.x[0]), float(self.x[1]), float(self.x[2]))

    def velocity(self) -> tuple[float, float, float]:
        """Estimated v_W [m/s]."""
        return (float(self.x[3]), float(self.x[4]), float(self.x[5]))
