"""FlightReference: rest before the plan, the plan, then the hover at the last waypoint (section 5.3)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from standin_plan import QuinticWaypointPlan

from gcs.control.reference import FlightReference
from gcs.types import RefSample

ZERO = (0.0, 0.0, 0.0)


class MovingEndPlan:
    """A plan that ends moving (not at rest), to show the hover has exactly zero v and a."""

    t0_s = 2.0
    tf_s = 4.0

    def sample(self, t: float) -> RefSample:
        return RefSample((t, 2.0 * t, -t), (1.0, 2.0, -1.0), (0.1, 0.0, 0.0))


@pytest.fixture
def ref() -> FlightReference:
    return FlightReference(QuinticWaypointPlan(), hover_s=5.0)


def test_times(ref):
    assert (ref.t0_s, ref.t_traj_end_s, ref.tf_s, ref.hover_s) == (0.0, 15.0, 20.0, 5.0)


def test_before_during_after(ref):
    plan = ref.plan
    assert ref.sample(-3.0) == RefSample((0.0, 0.0, 0.0), ZERO, ZERO)
    assert ref.sample(7.3) == plan.sample(7.3)
    assert ref.sample(15.0) == plan.sample(15.0)
    assert ref.sample(15.0001) == RefSample((2.0, 0.0, 0.0), ZERO, ZERO)
    assert ref.sample(20.0) == RefSample((2.0, 0.0, 0.0), ZERO, ZERO)
    assert ref.sample(1e9) == RefSample((2.0, 0.0, 0.0), ZERO, ZERO)


@settings(max_examples=2000, deadline=None)
@given(st.floats(-100.0, 100.0))
def test_hover_segments_are_at_rest(t):
    r = FlightReference(MovingEndPlan(), hover_s=1.0)
    s = r.sample(t)
    if t < 2.0:
        assert s == RefSample((2.0, 4.0, -2.0), ZERO, ZERO)
    elif t <= 4.0:
        assert s == MovingEndPlan().sample(t)
    else:
        assert s == RefSample((4.0, 8.0, -4.0), ZERO, ZERO)


def test_continuous_at_the_junctions_for_a_rest_to_rest_plan(ref):
    for t in (0.0, 15.0):
        a, b = ref.sample(math.nextafter(t, -1.0)), ref.sample(math.nextafter(t, 100.0))
        for u, w in zip((*a.p_W, *a.v_W, *a.a_W), (*b.p_W, *b.v_W, *b.a_W), strict=True):
            assert abs(u - w) < 1e-9


def test_nan_time_is_refused(ref):
    with pytest.raises(ValueError, match="NaN"):
        ref.sample(math.nan)


@pytest.mark.parametrize("hover", [-1.0, math.nan, math.inf])
def test_bad_hover_is_refused(hover):
    with pytest.raises(ValueError, match="hover_s"):
        FlightReference(QuinticWaypointPlan(), hover_s=hover)
