"""Random missions (tests/planning/random_missions.py): each is verified, or rejected with a checked certificate.

No crash, no rejection without proof (the 19 false rejections of the issue: a singular refinement matrix at
end times like 15.3 s, and an eps_c derived from (52) alone that the design then refused).
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.planning import Planner, plan_mission
from gcs.planning.infeasibility import CertifiedInfeasibleError
from tests.planning.random_missions import base_mission, random_mission

BASE = base_mission()


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_a_random_mission_is_verified_or_proven_infeasible(seed):
    mission = random_mission(BASE, np.random.default_rng(seed), seed)
    try:
        result = plan_mission(mission, Planner())
    except CertifiedInfeasibleError as exc:
        v, msg = exc.verdict, str(exc)
        assert "\n" not in msg
        assert "infeasibility certificate" in msg
        assert v.bty < 0.0
        assert v.radius_m >= 1e4
        assert sum(v.shares.values()) == pytest.approx(1.0)
        assert 0 <= v.segment < len(mission.waypoint_times_s) - 1
        t0, t1 = mission.waypoint_times_s[v.segment], mission.waypoint_times_s[v.segment + 1]
        assert t0 - 1e-9 <= v.t_from_s <= v.t_to_s <= t1 + 1e-9
        if v.eps_d_needed_deg is not None:  # the measured fix is a fix, and about the least one
            more = math.radians(v.eps_d_needed_deg + 0.01)
            fixed = Planner().plan(replace(mission, eps_d=more))[1]
            assert fixed.dense.max_eps_deg <= v.eps_d_needed_deg + 0.01
            with pytest.raises(CertifiedInfeasibleError):
                Planner().plan(replace(mission, eps_d=math.radians(v.eps_d_needed_deg - 0.02)))
        if v.control_points_enough is not None:  # the larger spline it names plans and verifies
            bigger = replace(mission, spline=replace(mission.spline, n_control_points=v.control_points_enough))
            assert Planner().plan(bigger)[1].dense.ok
            assert f"spline.control_points: {v.control_points_enough}" in msg
        return
    r = result.report
    assert result.ok, r.dense.violations
    assert r.solver == "clarabel"
    assert r.solver_status in ("Solved", "AlmostSolved")
    assert r.duality_gap is not None
    assert abs(r.duality_gap) <= 1e-6 * max(1.0, r.cost)
    assert r.dense.max_eps_deg <= math.degrees(mission.eps_d)
    assert mission.g - mission.delta_g_m_s2 <= r.dense.min_thrust_m_s2
    assert r.dense.max_thrust_m_s2 <= mission.g + mission.delta_g_m_s2
    assert r.dense.max_waypoint_error_m <= 1e-6
    assert result.design_report.eps_c_derived
