"""Closed-loop simulator of the ideal translational model (2) with the thrust saturation (4).

The tracker is sampled at control_hz (zero-order hold); the plant is integrated at inner_hz. The
attitude either follows the commanded roll/pitch perfectly (Remark 1 in the limit, tau_s = 0) or
through a first-order lag phi_dot = (phi_r - phi) / tau (the perturbation d_q of (66)-(69), section
4.3). Yaw is not controlled: psi_dot = yaw_rate_r + yaw_drift_rad_s. The tracker sees the true state.

Integration over one inner step h with the commands held: the attitude has its exact solution
(exponential approach), the acceleration (2) is evaluated at s = 0, h/2, h and the velocity/position
are advanced with Simpson's rule (exact for an acceleration quadratic in s). Pure, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.control.reference import FlightReference
from gcs.control.tracker import Tracker
from gcs.types import Vec3, VehicleState

IAE_WINDOW_S = (0.0, 20.0)  # section 5.3: IAE = int_0^20 ||xi_ref - xi|| dt


@dataclass(frozen=True)
class ClosedLoopResult:
    """Arrays of one closed-loop run. Inner-rate arrays have N rows, command arrays M rows."""

    t_s: np.ndarray  # (N,) s
    p_W: np.ndarray  # (N, 3) m
    v_W: np.ndarray  # (N, 3) m/s
    p_ref_W: np.ndarray  # (N, 3) m
    attitude: np.ndarray  # (N, 3) rad: roll, pitch, yaw (actual)
    thrust_m_s2: np.ndarray  # (N,) m/s^2, actual T = min(T_r, T_limit) (4)
    t_cmd_s: np.ndarray  # (M,) s
    roll_r: np.ndarray  # (M,) rad
    pitch_r: np.ndarray  # (M,) rad
    thrust_r_m_s2: np.ndarray  # (M,) m/s^2, T_r
    thrust16: np.ndarray  # (M,) int
    u: np.ndarray  # (M, 3) m/s^2
    lam: np.ndarray  # (M, 3) m/s^2
    saturated: np.ndarray  # (M, 3) bool
    faults: tuple[str | None, ...]  # (M,)
    iae: float  # m s, section 5.3 over IAE_WINDOW_S (clipped to the simulated span)

    @property
    def error_norm(self) -> np.ndarray:
        """||xi_ref - xi|| at the inner-rate samples [m]."""
        return np.linalg.norm(self.p_ref_W - self.p_W, axis=1)


def thrust_direction(roll: float, pitch: float, yaw: float) -> Vec3:
    """Third column of the rotation (1), R e_z: the thrust direction in the inertial frame, eq. (2)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    return (cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct)


def translational_acc(roll: float, pitch: float, yaw: float, thrust: float, g: float) -> Vec3:
    """Translational dynamics xi_ddot = -g e_z + R e_z T, eq. (2)."""
    bx, by, bz = thrust_direction(roll, pitch, yaw)
    return (bx * thrust, by * thrust, bz * thrust - g)


def integrated_abs_error(
    t_s: np.ndarray, err: np.ndarray, window: tuple[float, float] = IAE_WINDOW_S
) -> float:
    """IAE = integral of ||xi_ref - xi|| dt over window (trapezoid rule), section 5.3."""
    m = (t_s >= window[0] - 1e-12) & (t_s <= window[1] + 1e-12)
    if m.sum() < 2:
        return 0.0
    tt, ee = t_s[m], err[m]
    return float(np.sum(0.5 * (ee[1:] + ee[:-1]) * np.diff(tt)))


def simulate_closed_loop(
    tracker: Tracker,
    reference: FlightReference,
    *,
    t_end_s: float | None = None,
    p0_W: Vec3 | None = None,
    v0_W: Vec3 = (0.0, 0.0, 0.0),
    yaw0: float = 0.0,
    tau_s: float = 0.0,
    yaw_drift_rad_s: float = 0.0,
    inner_hz: int = 1000,
    control_hz: int = 100,
    quantize_thrust16: bool = False,
    iae_window: tuple[float, float] = IAE_WINDOW_S,
) -> ClosedLoopResult:
    """Fly reference with tracker on the ideal model (2)+(4), from reference.t0_s to t_end_s.

    tau_s = 0: perfect attitude tracking; tau_s > 0: first-order attitude lag. quantize_thrust16
    applies the thrust the 16-bit command really produces (ThrustCurve) instead of T_r.
    """
    if inner_hz % control_hz != 0:
        raise ValueError(f"inner_hz = {inner_hz} must be a multiple of control_hz = {control_hz}")
    if not (tau_s >= 0.0 and math.isfinite(tau_s)):
        raise ValueError(f"tau_s = {tau_s!r} s must be a finite number >= 0")
    d = tracker.design
    g = d.g
    t_limit = d.thrust_limit_m_s2
    curve = tracker.curve
    t0 = reference.t0_s
    t_end = reference.tf_s if t_end_s is None else t_end_s
    sub = inner_hz // control_hz
    h = 1.0 / inner_hz
    n_cmd = round((t_end - t0) * control_hz)
    n = n_cmd * sub + 1

    p = list(reference.sample(t0).p_W if p0_W is None else p0_W)
    v = list(v0_W)
    roll = pitch = 0.0
    yaw = yaw0

    ts = np.empty(n)
    P = np.empty((n, 3))
    V = np.empty((n, 3))
    PR = np.empty((n, 3))
    ATT = np.empty((n, 3))
    TH = np.empty(n)
    tc = np.empty(n_cmd)
    rr = np.empty(n_cmd)
    pr = np.empty(n_cmd)
    trr = np.empty(n_cmd)
    t16 = np.empty(n_cmd, dtype=np.int64)
    U = np.empty((n_cmd, 3))
    L = np.empty((n_cmd, 3))
    S = np.empty((n_cmd, 3), dtype=bool)
    faults: list[str | None] = []

    def record(i: int, t: float, thrust: float) -> None:
        ts[i] = t
        P[i] = p
        V[i] = v
        PR[i] = reference.sample(t).p_W
        ATT[i] = (roll, pitch, yaw)
        TH[i] = thrust

    decay = math.exp(-h / tau_s) if tau_s > 0.0 else 0.0
    decay_half = math.exp(-0.5 * h / tau_s) if tau_s > 0.0 else 0.0
    i = 0
    thrust = 0.0
    for k in range(n_cmd):
        t = t0 + k / control_hz
        state = VehicleState(
            t_s=t, p_W=(p[0], p[1], p[2]), v_W=(v[0], v[1], v[2]), roll=roll, pitch=pitch, yaw=yaw
        )
        cmd = tracker.command(reference.sample(t), state)
        tc[k] = t
        rr[k], pr[k], trr[k], t16[k] = cmd.roll_r, cmd.pitch_r, cmd.thrust_m_s2, cmd.thrust16
        U[k], L[k], S[k] = cmd.u, cmd.lam, cmd.saturated
        faults.append(cmd.fault)
        t_cmd = curve.normalized_thrust(cmd.thrust16) if quantize_thrust16 else cmd.thrust_m_s2
        thrust = min(t_cmd, t_limit)  # (4)
        yaw_rate = cmd.yaw_rate_r + yaw_drift_rad_s
        if tau_s == 0.0:
            roll, pitch = cmd.roll_r, cmd.pitch_r
        if k == 0:
            record(0, t, thrust)
        for j in range(sub):
            a0 = translational_acc(roll, pitch, yaw, thrust, g)
            r_mid = cmd.roll_r + (roll - cmd.roll_r) * decay_half
            p_mid = cmd.pitch_r + (pitch - cmd.pitch_r) * decay_half
            am = translational_acc(r_mid, p_mid, yaw + 0.5 * h * yaw_rate, thrust, g)
            roll = cmd.roll_r + (roll - cmd.roll_r) * decay
            pitch = cmd.pitch_r + (pitch - cmd.pitch_r) * decay
            yaw = math.remainder(yaw + h * yaw_rate, 2.0 * math.pi)
            a1 = translational_acc(roll, pitch, yaw, thrust, g)
            for q in range(3):
                p[q] += h * v[q] + h * h / 6.0 * (a0[q] + 2.0 * am[q])
                v[q] += h / 6.0 * (a0[q] + 4.0 * am[q] + a1[q])
            i += 1
            record(i, t + (j + 1) * h, thrust)

    err = np.linalg.norm(PR - P, axis=1)
    return ClosedLoopResult(
        t_s=ts, p_W=P, v_W=V, p_ref_W=PR, attitude=ATT, thrust_m_s2=TH,
        t_cmd_s=tc, roll_r=rr, pitch_r=pr, thrust_r_m_s2=trr, thrust16=t16,
        u=U, lam=L, saturated=S, faults=tuple(faults),
        iae=integrated_abs_error(ts, err, iae_window),
    )
