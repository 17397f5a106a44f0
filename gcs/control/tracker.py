"""The saturated tracking controller of section 4: feedback linearization (35) on the nested
saturation (40)-(42), producing the attitude/thrust command the vehicle gets.

Pure math, no I/O, no clock. Scalar float math in the hot path (Tracker.command).

Guarantees (Prop. 4.3, shown by tests/control): for any finite state and any reference inside the
design (finite, |a_ref_q| < U_q), |u_q| <= U_q (39), u_z > -g (so Prop. 4.1 gives (36), never the
mirrored system (37)), |roll_r|, |pitch_r| <= eps_c (34) and T_r <= T_limit (33). Anything else
(NaN/inf state, NaN yaw, a reference outside the design) gets the safe command: level attitude,
hover thrust T = g, and a fault code. No NaN ever leaves this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcs.control.design import Design
from gcs.control.saturation import nested_saturation
from gcs.flatness import pitch_from_acc, roll_from_acc, thrust_from_acc, z4_from_yaw
from gcs.types import RefSample, Vec3, VehicleState
from protocols.thrust import ThrustCurve

FAULT_STATE_NOT_FINITE = "state_not_finite"
FAULT_YAW_NOT_FINITE = "yaw_not_finite"
FAULT_REFERENCE_NOT_FINITE = "reference_not_finite"
FAULT_REFERENCE_OUTSIDE_DESIGN = "reference_outside_design"

_DESIGN_RTOL = 1e-9  # relative slack on (47)-(48): a design solved to equality may be off by rounding

_isfinite = math.isfinite


@dataclass(frozen=True, slots=True)
class AttitudeThrustCommand:
    """What the tracker sends to the vehicle, with the internals that explain it.

    Angles in the paper's convention (positive pitch = nose down). thrust_m_s2 is T_r of (35a);
    thrust16 its value on the vehicle's 16-bit scale through the ThrustCurve (clamped to 0..65535,
    thrust16_clamped says so). fault is None for a normal command, else a short reason code and the
    command is the safe one (level, hover thrust).
    """

    roll_r: float  # rad, phi_r (35b)
    pitch_r: float  # rad, theta_r (35c), positive = nose down
    yaw_rate_r: float  # rad/s
    thrust_m_s2: float  # m/s^2, T_r (35a)
    thrust16: int  # 0..65535
    thrust16_clamped: bool
    u: Vec3  # m/s^2, virtual inputs (40)
    lam: Vec3  # m/s^2, saturation limits (41)
    saturated: tuple[bool, bool, bool]  # outer sigma of (40) clipped, per axis
    fault: str | None = None


def safe_command(
    design: Design, curve: ThrustCurve, fault: str | None, yaw_rate_r: float = 0.0, thrust_scale: float = 1.0
) -> AttitudeThrustCommand:
    """Level attitude and hover thrust T = g (u = 0 in (35)), tagged with the fault reason; the 16-bit
    value is the model's for T / thrust_scale (TS5, docs/equations.md)."""
    t16, clamped = curve.thrust16(design.g / thrust_scale)
    return AttitudeThrustCommand(
        roll_r=0.0,
        pitch_r=0.0,
        yaw_rate_r=yaw_rate_r if _isfinite(yaw_rate_r) else 0.0,
        thrust_m_s2=design.g,
        thrust16=t16,
        thrust16_clamped=clamped,
        u=(0.0, 0.0, 0.0),
        lam=(0.0, 0.0, 0.0),
        saturated=(False, False, False),
        fault=fault,
    )


def check_design(design: Design) -> None:
    """Raise ValueError unless the design meets what Prop. 4.3 needs: (45), (47), (48), U, K > 0.

    (46) depends on the reference and is checked at every step (lambda_q > 0, eq. (41)).
    """
    d = design
    vals = (d.eps_c, d.g, d.thrust_limit_m_s2, *d.U, *d.k1, *d.k2)
    if not all(_isfinite(v) for v in vals):
        raise ValueError(f"design has a non-finite value: {d!r}")
    if not 0.0 < d.eps_c < 0.5 * math.pi:
        raise ValueError(f"design eps_c = {d.eps_c!r} rad must be in (0, pi/2), eq. (34)")
    if not (d.g > 0.0 and all(v > 0.0 for v in (*d.U, *d.k1, *d.k2))):
        raise ValueError(f"design g, U_q, K_q1, K_q2 must all be > 0, eq. (40): {d!r}")
    ux, uy, uz = d.U
    if not uz < d.g:
        raise ValueError(f"design U_z = {uz} must be < g = {d.g}, eq. (45)")
    lhs47 = math.hypot(ux, uy)
    rhs47 = (d.g - uz) * math.tan(d.eps_c)
    if lhs47 > rhs47 * (1.0 + _DESIGN_RTOL):
        raise ValueError(
            f"design violates eq. (47): sqrt(U_x^2 + U_y^2) = {lhs47:.6g} > "
            f"(g - U_z) tan(eps_c) = {rhs47:.6g}"
        )
    t_bound = thrust_from_acc(ux, uy, uz + d.g)
    if t_bound > d.thrust_limit_m_s2 * (1.0 + _DESIGN_RTOL):
        raise ValueError(
            f"design violates eq. (48): thrust bound {t_bound:.6g} > T_limit {d.thrust_limit_m_s2}"
        )


def check_scale_bounds(design: Design, curve: ThrustCurve, s_min: float, s_max: float) -> None:
    """Raise ValueError unless the thrust-scale bounds keep the proof (TS6, docs/equations.md): for every
    estimate s in [s_min, s_max] the 16-bit value of T_r / s stays inside the curve's range for every T_r
    the design allows (50), so the command is T_r / s exactly, never clamped."""
    if not (_isfinite(s_min) and _isfinite(s_max) and 0.0 < s_min <= 1.0 <= s_max):
        raise ValueError(f"thrust scale bounds [{s_min!r}, {s_max!r}] must be finite with 0 < s_min <= 1 <= s_max")
    t_bound = min(thrust_from_acc(design.U[0], design.U[1], design.U[2] + design.g), design.thrust_limit_m_s2)
    if t_bound / s_min > curve.t_max_m_s2:
        raise ValueError(
            f"thrust scale s_min = {s_min:g}: the thrust bound {t_bound:.4g} m/s^2 of (50) over s_min exceeds the "
            f"curve's full thrust {curve.t_max_m_s2:.4g} m/s^2 (TS6); raise s_min or lower U"
        )
    if (design.g - design.U[2]) / s_max < curve.normalized_thrust(0.0):
        raise ValueError(f"thrust scale s_max = {s_max:g}: the least thrust (g - U_z) / s_max is below the "
                         "curve's idle thrust (TS6); lower s_max")


@dataclass(frozen=True)
class Tracker:
    """Saturated tracking controller, eqs. (35), (40)-(42), with the safe-command fallback.

    Frozen configuration: the bound design, the vehicle's thrust curve and the yaw rate command
    (0 in the paper: yaw is not controlled; the measured yaw enters through z4, Remark 5).
    """

    design: Design
    curve: ThrustCurve = field(default_factory=ThrustCurve)
    yaw_rate_r: float = 0.0  # rad/s
    scale_bounds: tuple[float, float] = (1.0, 1.0)  # [s_min, s_max] of a thrust-scale estimate (TS4-TS6)

    def __post_init__(self) -> None:
        check_design(self.design)
        if self.scale_bounds != (1.0, 1.0):
            check_scale_bounds(self.design, self.curve, *self.scale_bounds)
        if not _isfinite(self.yaw_rate_r):
            raise ValueError(f"yaw_rate_r = {self.yaw_rate_r!r} rad/s must be finite")

    def clip_scale(self, thrust_scale: float) -> float:
        """The estimate the tracker uses: clipped to scale_bounds (TS4); 1 if not finite."""
        lo, hi = self.scale_bounds
        if not _isfinite(thrust_scale):
            return 1.0
        return lo if thrust_scale < lo else hi if thrust_scale > hi else thrust_scale

    def safe(self, fault: str | None, thrust_scale: float = 1.0) -> AttitudeThrustCommand:
        """The safe command of this tracker (level, hover thrust) with a fault code."""
        return safe_command(self.design, self.curve, fault, self.yaw_rate_r, self.clip_scale(thrust_scale))

    def command(self, ref: RefSample, state: VehicleState, thrust_scale: float = 1.0) -> AttitudeThrustCommand:
        """Attitude/thrust command: law (40)-(41) per axis, then (35a)-(35c) with the measured yaw; the 16-bit
        value is the curve's for T_r / s with s the thrust-scale estimate clipped to scale_bounds (TS5)."""
        return self._command(ref, state, self.clip_scale(thrust_scale))

    def _command(self, ref: RefSample, state: VehicleState, s_hat: float) -> AttitudeThrustCommand:
        d = self.design
        px, py, pz = state.p_W
        vx, vy, vz = state.v_W
        if not (
            _isfinite(px) and _isfinite(py) and _isfinite(pz)
            and _isfinite(vx) and _isfinite(vy) and _isfinite(vz)
            and _isfinite(state.roll) and _isfinite(state.pitch)
        ):
            return self.safe(FAULT_STATE_NOT_FINITE, s_hat)
        yaw = state.yaw
        if not _isfinite(yaw):
            return self.safe(FAULT_YAW_NOT_FINITE, s_hat)
        rx, ry, rz = ref.p_W
        rvx, rvy, rvz = ref.v_W
        ax, ay, az = ref.a_W
        if not (
            _isfinite(rx) and _isfinite(ry) and _isfinite(rz)
            and _isfinite(rvx) and _isfinite(rvy) and _isfinite(rvz)
            and _isfinite(ax) and _isfinite(ay) and _isfinite(az)
        ):
            return self.safe(FAULT_REFERENCE_NOT_FINITE, s_hat)
        Ux, Uy, Uz = d.U
        if not (abs(ax) < Ux and abs(ay) < Uy and abs(az) < Uz):
            return self.safe(FAULT_REFERENCE_OUTSIDE_DESIGN, s_hat)
        k1x, k1y, k1z = d.k1
        k2x, k2y, k2z = d.k2
        # e = q_ref - q may overflow to +-inf for huge finite values; nested_saturation handles it.
        ux_, lx, sx = nested_saturation(rx - px, rvx - vx, ax, Ux, k1x, k2x)
        uy_, ly, sy = nested_saturation(ry - py, rvy - vy, ay, Uy, k1y, k2y)
        uz_, lz, sz = nested_saturation(rz - pz, rvz - vz, az, Uz, k1z, k2z)
        k3 = uz_ + d.g  # > 0: |u_z| <= U_z < g, (45)
        z4 = z4_from_yaw(yaw)
        t_r = thrust_from_acc(ux_, uy_, k3)
        roll = roll_from_acc(ux_, uy_, k3, z4)
        pitch = pitch_from_acc(ux_, uy_, k3, z4)
        # (34) and (33) hold by (49)-(50); the clamps only absorb rounding of a design at equality.
        eps_c = d.eps_c
        if roll > eps_c:
            roll = eps_c
        elif roll < -eps_c:
            roll = -eps_c
        if pitch > eps_c:
            pitch = eps_c
        elif pitch < -eps_c:
            pitch = -eps_c
        t_r = min(t_r, d.thrust_limit_m_s2)
        t16, clamped = self.curve.thrust16(t_r / s_hat if s_hat != 1.0 else t_r)  # (TS5)
        return AttitudeThrustCommand(
            roll, pitch, self.yaw_rate_r, t_r, t16, clamped,
            (ux_, uy_, uz_), (lx, ly, lz), (sx, sy, sz), None,
        )
