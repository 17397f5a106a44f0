"""Online estimate of the thrust scale s: the vehicle's real thrust over what the ground station's thrust
curve says for the same 16-bit command (s = m_model / m_vehicle for a mass error; s < 1 for a weak battery).

Model (docs/equations.md, "thrust scale"): the vertical line of (2) with a scaled thrust,

    z_ddot = s h - g,    h = T_cmd cos(phi) cos(theta)                                        (TS1)

where T_cmd is the normalized thrust the model gives the command that was sent, and phi, theta the
measured attitude. A two-state Kalman filter on x = (v_z, s) with the measured vertical velocity:

    v_z[k+1] = v_z[k] + dt (h[k] s[k] - g),   s[k+1] = s[k] + w_s                              (TS2)
    y[k] = v_z[k] + n                                                                         (TS3)

(the idea of PX4's hover thrust estimator, a Kalman filter of hover thrust on vertical acceleration;
here the velocity is the measurement, so no differentiated noise enters). The state is clamped to
[s_min, s_max] and the variance of s to [var_min, var_max] (TS4): the tracker is proven only for an
estimate inside those bounds (Tracker.check_scale_bounds). "valid" once the standard deviation of s has
stayed below valid_std for valid_hold_s; "invalid" at once when it rises above.

Take-off ramp (TS7): on the floor nothing moves, so (TS2)-(TS3) learn nothing, and a vehicle weaker than
the model may not lift at all (the nested saturation (40) asks for at most lambda_z / 2 at zero velocity
error). While the vehicle rests on the floor and the tracker asks it up, s decreases at ramp_per_s (the
thrust sent rises) down to s_min, with its variance reset to the prior's so that (TS2)-(TS3) take over
from lift-off. The ramp stays inside [s_min, s_max], so (TS5)-(TS6) hold during it.

Pure: a frozen state and a step function, no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_isfinite = math.isfinite


@dataclass(frozen=True)
class ThrustScaleConfig:
    """Tuning and bounds of the estimator (units in the names)."""

    s_min: float = 0.8  # least thrust scale the tracker is designed for (TS4)
    s_max: float = 1.25  # largest thrust scale (TS4)
    s0: float = 1.0  # initial estimate: the model is right
    s0_std: float = 0.1  # initial standard deviation of s
    accel_noise_std_m_s2: float = 0.3  # unmodelled vertical acceleration (attitude lag, drag), process noise of v_z
    scale_walk_std_per_s: float = 0.02  # random walk of s per sqrt(second) (battery sag, a payload change)
    velocity_noise_std_m_s: float = 0.05  # noise of the measured vertical velocity (TS3)
    var_min: float = 1e-6  # clamp of the variance of s (TS4): it never stops learning
    var_max: float = 0.04  # clamp of the variance of s: std 0.2
    valid_std: float = 0.02  # std of s below which the estimate counts as converged
    valid_hold_s: float = 0.5  # s the std must stay below valid_std before "valid"
    ramp_per_s: float = 0.2  # take-off ramp (TS7): decrease of s per second while held on the floor

    def __post_init__(self) -> None:
        vals = (self.s_min, self.s_max, self.s0, self.s0_std, self.accel_noise_std_m_s2, self.scale_walk_std_per_s,
                self.velocity_noise_std_m_s, self.var_min, self.var_max, self.valid_std, self.valid_hold_s)
        if not all(_isfinite(v) for v in vals):
            raise ValueError(f"thrust-scale estimator settings must be finite: {self!r}")
        if not 0.0 < self.s_min <= self.s0 <= self.s_max:
            raise ValueError(f"thrust scale bounds need 0 < s_min <= s0 <= s_max, got {self.s_min}, {self.s0}, "
                             f"{self.s_max}")
        if not (0.0 < self.var_min <= self.var_max and self.velocity_noise_std_m_s > 0.0):
            raise ValueError("thrust-scale estimator needs 0 < var_min <= var_max and a velocity noise > 0")


@dataclass(frozen=True, slots=True)
class ThrustScaleState:
    """Estimate after the last update: (v_z, s) with its covariance P = [[p_vv, p_vs], [p_vs, p_ss]]."""

    v_z: float  # m/s, filtered vertical velocity
    s: float  # thrust scale (1 = the model is right)
    p_vv: float
    p_vs: float
    p_ss: float
    updates: int = 0  # measurements folded in
    valid_for_s: float = 0.0  # s the std of s has been below valid_std
    valid: bool = False

    @property
    def s_std(self) -> float:
        return math.sqrt(self.p_ss)


def initial_state(cfg: ThrustScaleConfig, v_z: float = 0.0) -> ThrustScaleState:
    """The prior: s = s0 with std s0_std, v_z as measured."""
    var = min(max(cfg.s0_std**2, cfg.var_min), cfg.var_max)
    return ThrustScaleState(v_z=v_z if _isfinite(v_z) else 0.0, s=cfg.s0,
                            p_vv=cfg.velocity_noise_std_m_s**2, p_vs=0.0, p_ss=var)


def vertical_specific_thrust(thrust_cmd_m_s2: float, roll: float, pitch: float) -> float:
    """h of (TS1): the model's normalized thrust of the command sent, projected on the world z axis."""
    return thrust_cmd_m_s2 * math.cos(roll) * math.cos(pitch)


def step(cfg: ThrustScaleConfig, x: ThrustScaleState, h_m_s2: float, dt_s: float, v_z_meas: float,
         g: float) -> ThrustScaleState:
    """One predict (TS2) with the vertical thrust h applied over dt, one update with y = v_z_meas (TS3), clamps (TS4).

    Non-finite inputs or dt <= 0 leave the state unchanged (never a NaN in the estimate).
    """
    if not (_isfinite(h_m_s2) and _isfinite(v_z_meas) and _isfinite(dt_s) and dt_s > 0.0):
        return x
    # Predict: F = [[1, dt h], [0, 1]], Q = diag(q_v dt, q_s dt).
    a = dt_s * h_m_s2
    v = x.v_z + dt_s * (h_m_s2 * x.s - g)
    s = x.s
    q_v = (cfg.accel_noise_std_m_s2 * dt_s) ** 2  # acceleration noise held over dt
    q_s = cfg.scale_walk_std_per_s**2 * dt_s
    p_vv = x.p_vv + 2.0 * a * x.p_vs + a * a * x.p_ss + q_v
    p_vs = x.p_vs + a * x.p_ss
    p_ss = x.p_ss + q_s
    # Update with H = [1, 0].
    r = cfg.velocity_noise_std_m_s**2
    innov = v_z_meas - v
    sv = p_vv + r
    k_v, k_s = p_vv / sv, p_vs / sv
    v += k_v * innov
    s += k_s * innov
    p_vv, p_vs, p_ss = (1.0 - k_v) * p_vv, (1.0 - k_v) * p_vs, p_ss - k_s * p_vs
    # Clamps (TS4): the estimate stays inside the bounds the tracker is proven for.
    s = min(max(s, cfg.s_min), cfg.s_max)
    p_ss = min(max(p_ss, cfg.var_min), cfg.var_max)
    p_vv = max(p_vv, 1e-12)
    lim = math.sqrt(p_vv * p_ss)
    p_vs = min(max(p_vs, -lim), lim)  # keep P positive semi-definite after the clamps
    below = math.sqrt(p_ss) < cfg.valid_std
    held = x.valid_for_s + dt_s if below else 0.0
    return ThrustScaleState(v, s, p_vv, p_vs, p_ss, x.updates + 1, held, below and held >= cfg.valid_hold_s)


def takeoff_ramp(cfg: ThrustScaleConfig, x: ThrustScaleState, dt_s: float) -> ThrustScaleState:
    """(TS7): one step of the take-off ramp, s -> max(s_min, s - ramp_per_s dt), variance back to the prior's."""
    if not (_isfinite(dt_s) and dt_s > 0.0):
        return x
    var = min(max(cfg.s0_std**2, cfg.var_min), cfg.var_max)
    return ThrustScaleState(x.v_z, max(cfg.s_min, x.s - cfg.ramp_per_s * dt_s), x.p_vv, 0.0, var, x.updates, 0.0,
                            False)
