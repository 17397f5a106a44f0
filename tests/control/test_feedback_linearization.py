"""Prop. 4.1: (35) fed into (2) gives (36) for u_z >= -g and the mirrored (37) below; Appendix A."""

from __future__ import annotations

import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st
from paper_design import PAPER_DESIGN

from gcs.control.ideal_model import thrust_direction, translational_acc
from gcs.control.saturation import nested_saturation
from gcs.control.tracker import Tracker
from gcs.flatness import pitch_from_acc, roll_from_acc, thrust_from_acc, z4_from_yaw
from gcs.types import RefSample, VehicleState

G = 9.81
acc = st.floats(-30.0, 30.0)
yaw = st.floats(-20.0, 20.0)


def law35(ux: float, uy: float, uz: float, psi: float) -> tuple[float, float, float]:
    """(T_r, phi_r, theta_r) of (35a)-(35c) with the measured yaw through z4 (Remark 5)."""
    k3 = uz + G
    z4 = z4_from_yaw(psi)
    return thrust_from_acc(ux, uy, k3), roll_from_acc(ux, uy, k3, z4), pitch_from_acc(ux, uy, k3, z4)


def test_rotation_third_column_is_unit_and_level_is_up():
    assert thrust_direction(0.0, 0.0, 1.3) == (0.0, 0.0, 1.0)
    bx, by, bz = thrust_direction(0.3, -0.2, 2.0)
    assert math.isclose(bx * bx + by * by + bz * bz, 1.0, rel_tol=1e-15)
    # positive pitch (nose down) at yaw 0 accelerates along +x; positive roll along -y (eq. (1))
    assert thrust_direction(0.0, 0.1, 0.0)[0] > 0.0
    assert thrust_direction(0.1, 0.0, 0.0)[1] < 0.0


@settings(max_examples=5000, deadline=None)
@given(acc, acc, acc, yaw)
def test_prop41_normal_branch_36(ux, uy, uz, psi):
    assume(uz + G >= 1e-3)
    t, phi, theta = law35(ux, uy, uz, psi)
    ax, ay, az = translational_acc(phi, theta, psi, t, G)
    tol = 1e-9 * (1.0 + t)
    assert abs(ax - ux) <= tol
    assert abs(ay - uy) <= tol
    assert abs(az - uz) <= tol


@settings(max_examples=5000, deadline=None)
@given(acc, acc, st.floats(-60.0, -G - 1e-3), yaw)
def test_prop41_mirrored_branch_37(ux, uy, uz, psi):
    """u_z < -g: the thrust cannot point down, (2) gives the mirrored, yaw-dependent system (37)."""
    t, phi, theta = law35(ux, uy, uz, psi)
    ax, ay, az = translational_acc(phi, theta, psi, t, G)
    c2, s2 = math.cos(2.0 * psi), math.sin(2.0 * psi)
    tol = 1e-9 * (1.0 + t)
    assert abs(ax - (-c2 * ux - s2 * uy)) <= tol
    assert abs(ay - (-s2 * ux + c2 * uy)) <= tol
    assert abs(az - (-uz - 2.0 * G)) <= tol


@settings(max_examples=3000, deadline=None)
@given(
    st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    st.tuples(st.floats(-0.71, 0.71), st.floats(-0.71, 0.71), st.floats(-2.59, 2.59)),
    yaw,
)
def test_tracker_command_fed_to_2_gives_u(p, v, a, psi):
    """The tracker's own output, applied to (2): xi_ddot = u, always the branch (36)."""
    tr = Tracker(PAPER_DESIGN)
    cmd = tr.command(RefSample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), a), VehicleState(0.0, p, v, 0.0, 0.0, psi))
    assert cmd.fault is None
    ax, ay, az = translational_acc(cmd.roll_r, cmd.pitch_r, psi, cmd.thrust_m_s2, G)
    for got, want in zip((ax, ay, az), cmd.u, strict=True):
        assert abs(got - want) <= 1e-12 * (1.0 + cmd.thrust_m_s2)


def _altitude(u_of, z0: float, dt: float = 1e-3, n: int = 8000) -> list[float]:
    """z of (38) under (35): z_ddot = |u_z + g| - g (Prop. 4.1 on the z axis)."""
    z, zd, out = z0, 0.0, []
    for _ in range(n):
        uz = u_of(z, zd)
        zdd = abs(uz + G) - G
        zd += dt * zdd
        z += dt * zd
        out.append(z)
    return out


def test_appendix_a_pd_enters_37_and_diverges_but_nested_saturation_does_not():
    kp, kd = 2.0, 3.0
    # 12 m above the target: u_z = -K_P z = -24 < -g, the mirrored branch: z_eq = 2g/K_P = 9.81 is
    # an unstable equilibrium (A1) and the vehicle climbs away
    pd = _altitude(lambda z, zd: -kd * zd - kp * z, 12.0)
    assert pd[-1] > 100.0
    # the same gains as the Table 2 z axis inside (40): |u_z| <= U_z < g, (36) always, converges
    U = PAPER_DESIGN.U[2]
    sat = _altitude(lambda z, zd: nested_saturation(-z, -zd, 0.0, U, 2.0, 3.0)[0], 12.0, n=30000)
    assert abs(sat[-1]) < 1e-3
    assert max(sat) <= 12.0 + 1e-12
