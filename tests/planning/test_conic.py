"""The certified program as a cone program (Clarabel): against IPOPT, its certificates, its sparse data."""

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import sparse

from gcs.errors import InfeasiblePlanError
from gcs.planning import Planner, plan_mission
from gcs.planning.conic import BACKOFF, ConicLengthProblem, Csc
from gcs.planning.infeasibility import CertifiedInfeasibleError
from gcs.planning.matrices import build_matrices, worst_violation
from gcs.planning.planner import equality_data, limits_of, structure_of

FAR = ((0, 0, 0), (20, 2, 1), (40, 2, 1), (50, 0, 0))


def test_csc_is_what_scipy_builds():
    rng = np.random.default_rng(5)
    for shape in ((1, 1), (7, 3), (40, 60), (5, 9)):
        M = rng.normal(size=shape) * (rng.uniform(size=shape) < 0.3)
        ours, ref = Csc.of(M), sparse.csc_matrix(M)
        ref.sort_indices()
        assert ours.shape == ref.shape
        np.testing.assert_array_equal(ours.indptr, ref.indptr)
        np.testing.assert_array_equal(ours.indices, ref.indices)
        np.testing.assert_array_equal(ours.data, ref.data)


def test_same_optimum_as_ipopt_with_a_duality_gap_and_inside_the_cones(paper_mission, paper_result):
    old = plan_mission(paper_mission, Planner(certified_solver="ipopt"))
    r = paper_result.report
    assert r.solver == "clarabel"
    assert r.solver_status == "Solved"
    assert abs(r.cost - old.report.cost) <= 1e-8 * r.cost
    np.testing.assert_allclose(paper_result.plan.control_points, old.plan.control_points, atol=1e-5)
    assert 0.0 <= abs(r.duality_gap) <= 1e-8
    m = build_matrices(structure_of(paper_mission))
    name, amount, where = worst_violation(
        m.C, m.constraint_params, paper_result.plan.control_points, limits_of(paper_mission), "certified"
    )
    assert amount <= 0.0, (name, amount, where)  # every refined control point inside the set, not just near it
    assert old.report.duality_gap is None  # IPOPT gives no gap: null, not 0


def test_a_tighter_limit_raises_the_cost_and_the_limit_binds(paper_mission):
    """Global optimum of a convex program: a smaller eps_d can only cost more, and the tilt then binds."""
    prob = ConicLengthProblem(build_matrices(structure_of(paper_mission)))
    W, lim = equality_data(paper_mission), limits_of(paper_mission)
    costs = [prob.solve(W, replace(lim, eps_d=math.radians(e))).cost for e in (8.0, 5.0, 4.5, 4.2)]
    assert all(a <= b + 1e-12 for a, b in itertools.pairwise(costs))
    tight = prob.solve(W, replace(lim, eps_d=math.radians(4.2)))
    Q = prob.C @ tight.control_points
    Q[:, 2] += lim.g
    eps = np.degrees(np.arctan2(np.hypot(Q[:, 0], Q[:, 1]), Q[:, 2]))
    assert 4.2 - 1e-3 <= eps.max() <= 4.2  # active, inside by the backoff only
    assert eps.max() <= 4.2 - math.degrees(math.tan(math.radians(4.2)) * BACKOFF) * 0.5


def test_a_certificate_is_confirmed_by_ipopt_on_the_same_constraints(paper_mission):
    far = replace(paper_mission, waypoints_W=FAR)
    with pytest.raises(CertifiedInfeasibleError) as exc:
        Planner().plan(far)
    v = exc.value.verdict
    assert v.family == "tilt"
    assert v.eps_d_needed_deg is not None
    assert v.eps_d_needed_deg > 5.0
    assert exc.value.solution.status == "PrimalInfeasible"
    with pytest.raises(InfeasiblePlanError):  # a second method, the old path, finds no feasible point either
        Planner(certified_solver="ipopt").plan(far)
    # The measured fix: eps_d a little above the figure plans, a little below does not.
    ok = Planner().plan(replace(far, eps_d=math.radians(v.eps_d_needed_deg + 0.01)))[1]
    assert ok.dense.ok
    with pytest.raises(CertifiedInfeasibleError):
        Planner().plan(replace(far, eps_d=math.radians(v.eps_d_needed_deg - 0.02)))


def test_infeasible_tilt_message_says_degrees_where_and_how_much(paper_mission):
    with pytest.raises(CertifiedInfeasibleError) as exc:
        plan_mission(replace(paper_mission, waypoints_W=FAR))
    msg = str(exc.value)
    assert "\n" not in msg
    assert "tilt limit" in msg
    assert "between waypoints" in msg
    assert "limits.eps_d_deg >= " in msg
    assert "deg more than 5" in msg
    assert "m/s^2" not in msg
