"""Flight profile (take-off, plan, hover, landing) and the loop's clocks and deadlines."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.control.reference import FlightReference
from gcs.runtime.clock import Deadlines, LockstepClock, WallClock
from gcs.runtime.profile import FlightProfile, Move, move_duration, quintic


@pytest.fixture(scope="module")
def paper_profile_floor():
    from gcs.mission import load_mission
    from gcs.planning import plan_mission

    r = plan_mission(load_mission("missions/floor-start.yaml"))
    ref = FlightReference(r.plan, r.mission.hover_s)
    return FlightProfile(ref, floor_start=True, floor_z_m=0.0, max_vertical_acc_m_s2=0.5 * r.design.U[2]), r


def test_quintic_is_rest_to_rest_with_the_documented_peak():
    u = np.linspace(0, 1, 100001)
    s = np.array([quintic(x) for x in u])
    assert s[0].tolist() == [0.0, 0.0, 0.0]
    assert s[-1].tolist() == [1.0, 0.0, 0.0]
    assert np.max(np.abs(s[:, 2])) == pytest.approx(10 / math.sqrt(3), rel=1e-6)
    np.testing.assert_allclose(np.gradient(s[:, 0], u)[1:-1], s[1:-1, 1], atol=1e-6)


@given(st.floats(0.01, 5.0), st.floats(0.05, 3.0))
def test_move_duration_keeps_peak_acceleration_below_the_limit(d, acc):
    dur = move_duration(d, acc)
    m = Move((0.0, 0.0, 0.0), (0.0, 0.0, d), 0.0, dur)
    peak = max(abs(m.sample(t).a_W[2]) for t in np.linspace(0, dur, 401))
    assert peak <= acc * (1 + 1e-9)


def test_floor_start_profile_is_continuous_and_inside_the_design(paper_profile_floor):
    prof, r = paper_profile_floor
    t = np.arange(prof.t_start_s, prof.t_end_s + 0.5, 0.001)
    samples = [prof.sample(float(x)) for x in t]
    p = np.array([s.p_W for s in samples])
    a = np.array([s.a_W for s in samples])
    assert p[0, 2] == pytest.approx(0.0)
    assert p[-1, 2] == pytest.approx(0.0)
    assert np.max(np.abs(np.diff(p, axis=0))) < 0.002  # no jumps at phase changes (1 ms steps)
    for q in range(3):
        assert np.max(np.abs(a[:, q])) < r.design.U[q]
    phases = [prof.phase(float(x)) for x in t]
    assert phases[0] == "takeoff"
    assert phases[-1] == "done"
    order = [ph for i, ph in enumerate(phases) if i == 0 or phases[i - 1] != ph]
    assert order == ["takeoff", "settle", "track", "hover", "land", "done"]


def test_deadlines_are_absolute_and_count_overruns():
    d = Deadlines(10.0, 100.0)
    assert d.deadline() == 10.0
    assert d.next(10.001) == pytest.approx(10.01)
    # At tick 2 (10.02) the loop is at 10.035: more than a period late, so tick 2 is skipped (an
    # overrun) and tick 3 (10.03, half a period late) runs at once.
    assert d.next(10.035) == pytest.approx(10.03)
    assert d.overruns == 1
    for _ in range(1000):
        d.next(d.deadline())
    assert d.deadline() == pytest.approx(10.0 + 1003 * 0.01, abs=1e-9)  # no drift


def test_lockstep_clock_never_goes_back_and_never_sleeps():
    c = LockstepClock()
    c.advance_to(1.5)
    c.advance_to(1.0)
    assert c.now() == 1.5
    c.sleep_until(2.0)
    assert c.now() == 2.0


def test_wall_clock_sleep_until_uses_the_injected_time():
    t = [0.0]
    slept = []

    def mono():
        t[0] += 0.0001
        return t[0]

    def sleep(s):
        slept.append(s)
        t[0] += s

    c = WallClock(mono, sleep, spin_s=0.0005)
    c.sleep_until(0.01)
    assert t[0] >= 0.01
    assert len(slept) == 1
