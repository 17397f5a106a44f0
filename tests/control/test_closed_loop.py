"""Closed loop on the ideal model (2)+(4): the paper mission (planner + bound design), section 5.3.

Perfect attitude (Remark 1 in the limit) and a first-order attitude lag (section 4.3, eq. (71)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_design import PAPER_DESIGN
from standin_plan import QuinticWaypointPlan

from gcs.control.design import Design
from gcs.control.ideal_model import ClosedLoopResult, simulate_closed_loop
from gcs.control.reference import FlightReference
from gcs.control.tracker import FAULT_REFERENCE_OUTSIDE_DESIGN, Tracker
from gcs.flatness import pitch_from_acc, roll_from_acc, z4_from_yaw
from gcs.mission import load_mission
from gcs.planning import plan_mission
from gcs.types import RefSample, VehicleState
from protocols.thrust import ThrustCurve

MISSION = "missions/paper.yaml"


@pytest.fixture(scope="module")
def paper():
    res = plan_mission(load_mission(MISSION))
    assert res.ok
    tracker = Tracker(res.design, ThrustCurve(res.mission.vehicle.mass_kg))
    return res, tracker, FlightReference(res.plan, res.mission.hover_s)


@pytest.fixture(scope="module")
def runs(paper):
    _, tracker, ref = paper
    return {
        "ideal": simulate_closed_loop(tracker, ref),
        "lag30": simulate_closed_loop(tracker, ref, tau_s=0.030),
        "lag30_yaw": simulate_closed_loop(tracker, ref, tau_s=0.030, yaw_drift_rad_s=0.5, yaw0=2.0),
    }


def assert_bounds(r: ClosedLoopResult, d: Design) -> None:
    assert np.all(np.isfinite(r.p_W))
    assert np.max(np.abs(r.roll_r)) <= d.eps_c
    assert np.max(np.abs(r.pitch_r)) <= d.eps_c
    assert np.max(r.thrust_r_m_s2) <= d.thrust_limit_m_s2
    assert np.all(np.abs(r.u) <= np.asarray(d.U))
    assert np.min(r.u[:, 2]) > -d.g  # never the mirrored system (37)
    assert np.all(r.thrust_m_s2 <= d.thrust_limit_m_s2)  # (4) never cuts: T = T_r


def test_paper_mission_timeline(paper):
    res, _, ref = paper
    assert (ref.t0_s, ref.t_traj_end_s, ref.tf_s) == (0.0, 15.0, 20.0)
    assert res.mission.hover_s == 5.0


def test_ideal_model_tracks_the_paper_mission(paper, runs):
    res, _, _ = paper
    r = runs["ideal"]
    assert r.t_s[0] == 0.0
    assert math.isclose(r.t_s[-1], 20.0, abs_tol=1e-9)
    assert set(r.faults) == {None}
    assert_bounds(r, res.design)
    # perfect attitude, perfect model, start on the reference: only the 100 Hz zero-order hold errs
    assert r.error_norm.max() < 5e-3
    assert r.error_norm[-1] < 1e-3
    assert 0.0 < r.iae < 0.02
    assert np.array_equal(r.thrust_m_s2[1:], np.repeat(r.thrust_r_m_s2, 10))  # T = T_r, (4) inactive
    # the IAE is the section 5.3 integral: recompute it independently from the arrays
    err = np.linalg.norm(r.p_ref_W - r.p_W, axis=1)
    assert math.isclose(r.iae, float(np.trapezoid(err, r.t_s)), rel_tol=1e-9)


def test_prop41_in_the_loop_acceleration_is_u(runs):
    """Perfect attitude, no yaw motion: each inner step's mean acceleration equals the held u (36)."""
    r = runs["ideal"]
    h = r.t_s[1] - r.t_s[0]
    acc = np.diff(r.v_W, axis=0) / h
    u_held = np.repeat(r.u, 10, axis=0)
    assert np.max(np.abs(acc - u_held)) < 1e-9


def test_attitude_lag_keeps_bounds_and_bounded_error(paper, runs):
    """Section 4.3: with a 30 ms attitude lag the perturbation d_q of (66)-(69) is bounded by (70),
    the error of (71) stays bounded and small, and it vanishes in the hover."""
    res, _, _ = paper
    r = runs["lag30"]
    assert set(r.faults) == {None}
    assert_bounds(r, res.design)
    assert r.error_norm.max() < 0.03
    assert r.error_norm[r.t_s >= 19.0].max() < 2e-3
    assert runs["ideal"].iae < r.iae < 0.15
    h = r.t_s[1] - r.t_s[0]
    acc = np.diff(r.v_W, axis=0) / h
    d = acc - np.repeat(r.u, 10, axis=0)
    t_r = np.repeat(r.thrust_r_m_s2, 10)
    assert np.all(np.abs(d[:, 0]) <= 4.0 * t_r)
    assert np.all(np.abs(d[:, 1]) <= 4.0 * t_r)
    assert np.all(np.abs(d[:, 2]) <= 2.0 * t_r)
    assert np.max(np.abs(d)) > 1e-3  # the lag really perturbs
    late = r.t_s[1:] >= 19.0
    assert np.max(np.abs(d[late])) < 0.02 * np.max(np.abs(d))  # d_q -> 0 (Prop. 4.5)


def test_yaw_drift_does_not_reach_the_position(paper, runs):
    """Remark 5: the measured yaw enters (35), so a drifting yaw leaves the tracking intact."""
    res, _, _ = paper
    r = runs["lag30_yaw"]
    assert_bounds(r, res.design)
    yaw = np.unwrap(r.attitude[:, 2])
    assert yaw[-1] - yaw[0] > 9.0  # about 10 rad of yaw over the flight
    assert r.error_norm.max() < 0.03
    assert r.iae < 2.0 * runs["lag30"].iae


def test_large_initial_error_recovers_within_bounds(paper):
    """Start 1.5 m off with 1.7 m/s of wrong velocity: every axis saturates, bounds hold, it converges."""
    res, tracker, ref = paper
    r = simulate_closed_loop(tracker, ref, tau_s=0.030, p0_W=(1.0, -1.0, 0.5), v0_W=(1.0, 0.0, -1.0), yaw0=-2.5)
    assert set(r.faults) == {None}
    assert_bounds(r, res.design)
    assert r.saturated.any(axis=0).all()
    assert r.error_norm[0] > 1.4
    assert r.error_norm[-1] < 2e-3


def test_quantized_thrust16_changes_little(paper, runs):
    _, tracker, ref = paper
    r = simulate_closed_loop(tracker, ref, tau_s=0.030, quantize_thrust16=True)
    assert abs(r.iae - runs["lag30"].iae) < 0.01
    assert r.error_norm.max() < 0.03


def test_table2_design_against_the_planned_mission_faults_where_outside(paper):
    """Paper Table 2 has U_y = 0.7168, but this plan's peak |y_ddot| is larger: a design violation.
    The tracker faults exactly where |a_ref_q| >= U_q and flies the safe command there."""
    _, _, ref = paper
    tr = Tracker(PAPER_DESIGN, ThrustCurve())
    r = simulate_closed_loop(tr, ref, t_end_s=10.0)
    a = np.array([ref.sample(t).a_W for t in r.t_cmd_s])
    outside = np.any(np.abs(a) >= np.asarray(PAPER_DESIGN.U), axis=1)
    assert outside.any()
    faults = np.array([f == FAULT_REFERENCE_OUTSIDE_DESIGN for f in r.faults])
    assert np.array_equal(faults, outside)
    assert np.all(r.roll_r[faults] == 0.0)
    assert np.all(r.thrust_r_m_s2[faults] == PAPER_DESIGN.g)
    assert_bounds(r, PAPER_DESIGN)


def test_standin_plan_with_table2_design():
    """The same loop on a quintic stand-in through the paper's waypoints, with Table 2 as printed."""
    plan = QuinticWaypointPlan()
    assert all(a < U for a, U in zip(plan.max_abs_acc(), PAPER_DESIGN.U, strict=True))
    tr = Tracker(PAPER_DESIGN, ThrustCurve())
    ref = FlightReference(plan, 5.0)
    ideal = simulate_closed_loop(tr, ref)
    lag = simulate_closed_loop(tr, ref, tau_s=0.030)
    for r in (ideal, lag):
        assert set(r.faults) == {None}
        assert_bounds(r, PAPER_DESIGN)
        assert r.error_norm[-1] < 2e-3
    assert ideal.iae < 0.02
    assert ideal.iae < lag.iae < 0.15


@settings(max_examples=3000, deadline=None)
@given(
    st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)),
    st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)),
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    st.floats(-10.0, 10.0),
)
def test_planned_design_bounds_hold_at_equality(paper, e, ed, frac, psi):
    """The planner's design (51) sits on (47) with equality: the raw (35) angles exceed eps_c by at
    most rounding, and the command (clamped for exactly that) never does."""
    res, tracker, _ = paper
    d = res.design
    a = tuple(f * U * (1.0 - 1e-9) for f, U in zip(frac, d.U, strict=True))
    cmd = tracker.command(RefSample(e, ed, a), VehicleState(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, psi))
    assert cmd.fault is None
    assert abs(cmd.roll_r) <= d.eps_c
    assert abs(cmd.pitch_r) <= d.eps_c
    assert cmd.thrust_m_s2 <= d.thrust_limit_m_s2
    assert cmd.u[2] > -d.g
    k3 = cmd.u[2] + d.g
    z4 = z4_from_yaw(psi)
    assert abs(roll_from_acc(cmd.u[0], cmd.u[1], k3, z4)) <= d.eps_c + 1e-12
    assert abs(pitch_from_acc(cmd.u[0], cmd.u[1], k3, z4)) <= d.eps_c + 1e-12
