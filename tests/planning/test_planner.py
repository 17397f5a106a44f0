"""The planner of section 3 on the paper's mission and on badly posed ones."""

import math
from dataclasses import replace

import numpy as np
import pytest

from gcs.errors import InfeasiblePlanError, MissionError
from gcs.planning import Planner, plan_mission
from gcs.planning.verify import dense_check

G = 9.81


def test_paper_mission_certified_meets_table_1(paper_result, paper_mission):
    r = paper_result
    assert r.report.mode == "certified"
    c = r.report.dense
    assert c.n_times >= 20000
    assert c.max_waypoint_error_m <= 1e-6
    assert c.max_boundary_velocity_error_m_s <= 1e-6
    assert c.max_boundary_acceleration_error_m_s2 <= 1e-6
    assert c.max_eps_deg <= 5.0
    assert c.min_thrust_m_s2 >= 0.95 * G
    assert c.max_thrust_m_s2 <= 1.05 * G
    assert r.ok
    # Waypoints at their times, from the plan itself (eq. 28).
    p = r.plan.evaluate(np.array(paper_mission.waypoint_times_s))
    np.testing.assert_allclose(p, np.array(paper_mission.waypoints_W), atol=1e-6)


def test_certified_holds_between_any_times_not_only_the_checked_ones(paper_result, paper_mission):
    """Random times (not on the dense grid) and a 10x denser check still meet (29)-(30)."""
    rng = np.random.default_rng(7)
    t = rng.uniform(paper_mission.t0_s, paper_mission.tf_s, 200000)
    a = paper_result.plan.evaluate(t, 2)
    k3 = a[:, 2] + G
    eps = np.degrees(np.arctan2(np.hypot(a[:, 0], a[:, 1]), k3))
    thrust = np.sqrt(a[:, 0] ** 2 + a[:, 1] ** 2 + k3**2)
    assert eps.max() <= 5.0
    assert thrust.min() >= 0.95 * G
    assert thrust.max() <= 1.05 * G


def test_sampled_mode_costs_almost_the_same_but_violates_between_samples(paper_mission, paper_result):
    sampled = plan_mission(replace(paper_mission, spline=replace(paper_mission.spline, constraint_mode="sampled")))
    ratio = paper_result.report.cost / sampled.report.cost
    assert 1.0 - 1e-9 <= ratio <= 1.005
    # The paper's way holds at its 100 samples but not in between: the reason certified is the default.
    assert sampled.report.dense.max_eps_deg > 5.0
    assert not sampled.ok


def test_fast_scalar_sample_agrees_with_the_basis_evaluation(paper_result):
    plan = paper_result.plan
    t = np.linspace(-1, 16, 1701)
    for ti in t:
        s = plan.sample(float(ti))
        for order, got in enumerate((s.p_W, s.v_W, s.a_W)):
            want = plan.evaluate_basis(np.array([ti]), order)[0]
            np.testing.assert_allclose(got, want, atol=1e-10)


def test_replanning_is_deterministic_and_uses_the_cache(paper_mission):
    planner = Planner()
    a = plan_mission(paper_mission, planner)
    b = plan_mission(paper_mission, planner)
    assert a.report.build_time_s > 0.0
    assert b.report.build_time_s == 0.0
    np.testing.assert_array_equal(a.plan.control_points, b.plan.control_points)


def test_waypoints_too_far_for_the_tilt_limit_are_infeasible_with_a_hint(paper_mission):
    far = replace(paper_mission, waypoints_W=((0, 0, 0), (20, 2, 1), (40, 2, 1), (50, 0, 0)))
    with pytest.raises(InfeasiblePlanError) as exc:
        plan_mission(far)
    msg = str(exc.value)
    assert "tilt limit" in msg
    assert "more time between waypoints" in msg
    assert "\n" not in msg


def test_a_climb_too_fast_for_the_thrust_band_is_infeasible(paper_mission):
    steep = replace(paper_mission, waypoints_W=((0, 0, 0), (0, 0, 6), (0, 0, 12), (0, 0, 18)))
    with pytest.raises(InfeasiblePlanError) as exc:
        plan_mission(steep)
    assert "thrust" in str(exc.value)


def test_too_few_control_points_is_a_mission_error(paper_mission):
    small = replace(paper_mission, spline=replace(paper_mission.spline, n_control_points=7))
    with pytest.raises(MissionError) as exc:
        plan_mission(small)
    assert "spline.control_points = 7" in str(exc.value)


def test_dense_check_flags_a_bad_curve(paper_result, paper_mission):
    """The verifier is not a rubber stamp: a scaled-up curve breaks the tilt bound and the waypoints."""
    bad = replace(paper_result.plan, control_points=paper_result.plan.control_points * 3.0)
    check = dense_check(bad, paper_mission)
    assert not check.ok
    assert any("tilt" in v for v in check.violations)
    assert any("waypoint" in v for v in check.violations)
    assert check.max_eps_deg > 5.0
    assert math.isfinite(check.max_thrust_m_s2)


def test_vectorized_evaluation_agrees_with_the_basis_for_sorted_and_shuffled_times(paper_result):
    """Plan.evaluate (per-interval products for sorted t, a gathered sum otherwise) equals eqs. (19), (24)."""
    plan = paper_result.plan
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([rng.uniform(-1.0, 16.0, 3000), np.unique(plan.knots)]))
    shuffled = rng.permutation(t)
    for order in range(4):
        want = plan.evaluate_basis(t, order)
        np.testing.assert_allclose(plan.evaluate(t, order), want, atol=1e-9)
        np.testing.assert_allclose(plan.evaluate(shuffled, order), plan.evaluate_basis(shuffled, order), atol=1e-9)
    assert np.abs(plan.evaluate(t, 2)).max() > 0.1  # not a zero curve


def test_sampled_mode_tilt_failure_is_stated_in_degrees(paper_mission):
    """IPOPT (sampled mode) cannot meet the tilt limit: the message gives the tilt reached in degrees."""
    far = replace(
        paper_mission,
        waypoints_W=((0, 0, 0), (20, 2, 1), (40, 2, 1), (50, 0, 0)),
        spline=replace(paper_mission.spline, constraint_mode="sampled"),
    )
    with pytest.raises(InfeasiblePlanError) as exc:
        plan_mission(far)
    msg = str(exc.value)
    assert "tilt limit" in msg
    assert "deg over eps_d" in msg
    reached = float(msg.split("eps reaches ")[1].split(" deg", maxsplit=1)[0])
    assert reached > 5.0
