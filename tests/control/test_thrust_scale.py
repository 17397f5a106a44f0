"""The thrust-scale estimate (TS1)-(TS4) alone, in seeded fixed-step scenarios (after PX4's hover thrust
estimator tests: still hover, convergence from a wrong start, noisy velocity, a step in the scale), its
clamps over random inputs, and the tracker's guarantees (TS5)-(TS6) with any estimate in the bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_design import PAPER_DESIGN

from gcs.control import thrust_scale as ts
from gcs.control.tracker import Tracker, check_scale_bounds
from gcs.types import RefSample, VehicleState
from protocols.thrust import ThrustCurve

G = 9.81
DT = 0.01
CFG = ts.ThrustScaleConfig()


def hover_run(s_true, seconds: float, rng: np.random.Generator | None = None, vel_noise: float = 0.0,
              accel_noise: float = 0.0) -> list[ts.ThrustScaleState]:
    """A vertical hover loop: thrust g / s_hat plus a PD on the measured velocity; the truth integrates
    z_ddot = s h - g (TS1). s_true(t) gives the true scale over time. Returns the state after every step."""
    x = ts.initial_state(CFG)
    v = 0.0
    out = []
    for k in range(round(seconds / DT)):
        t = k * DT
        v_meas = v + (rng.normal(0.0, vel_noise) if rng is not None and vel_noise else 0.0)
        h = G / x.s - 2.0 * v_meas  # the model thrust commanded (level: h = T_cmd)
        a = s_true(t) * h - G + (rng.normal(0.0, accel_noise) if rng is not None and accel_noise else 0.0)
        v += a * DT
        v_meas = v + (rng.normal(0.0, vel_noise) if rng is not None and vel_noise else 0.0)
        x = ts.step(CFG, x, h, DT, v_meas, G)
        out.append(x)
    return out


def first_within(states: list[ts.ThrustScaleState], s: float, tol: float, after_s: float = 0.0) -> float:
    """Time (s) from which the estimate stays within tol of s to the end."""
    k0 = round(after_s / DT)
    last_out = max((k for k in range(k0, len(states)) if abs(states[k].s - s) > tol), default=k0 - 1)
    return (last_out + 1) * DT - after_s


def test_still_hover_stays_at_one_and_becomes_valid():
    xs = hover_run(lambda _t: 1.0, 5.0)
    assert max(abs(x.s - 1.0) for x in xs) < 1e-9
    assert xs[-1].valid
    assert xs[-1].s_std < CFG.valid_std


@pytest.mark.parametrize("s_true", [0.85, 0.9, 0.95, 1.05, 1.1, 1.2])
def test_converges_from_a_wrong_start_within_1_5_s(s_true):
    xs = hover_run(lambda _t: s_true, 4.0)
    assert first_within(xs, s_true, 0.01) <= 1.5
    assert abs(xs[-1].s - s_true) < 1e-3


def test_noisy_velocity_and_acceleration_seeded():
    rng = np.random.default_rng(7)
    xs = hover_run(lambda _t: 0.9, 10.0, rng, vel_noise=0.03, accel_noise=0.3)
    tail = np.array([x.s for x in xs[500:]])
    assert abs(tail.mean() - 0.9) < 0.01
    assert tail.std() < 0.01
    assert first_within(xs, 0.9, 0.03) <= 3.0


def test_step_in_scale_reconverges_within_3_s():
    xs = hover_run(lambda t: 1.0 if t < 3.0 else 0.9, 8.0)
    assert abs(xs[299].s - 1.0) < 1e-6
    assert first_within(xs, 0.9, 0.01, after_s=3.0) <= 3.0


def test_clamped_at_the_bounds_and_never_nan():
    xs = hover_run(lambda _t: 0.5, 5.0)
    assert min(x.s for x in xs) >= CFG.s_min
    assert xs[-1].s == CFG.s_min
    xs = hover_run(lambda _t: 2.0, 5.0)
    assert max(x.s for x in xs) <= CFG.s_max
    assert xs[-1].s == CFG.s_max
    x = ts.initial_state(CFG)
    for bad in (math.nan, math.inf, -math.inf):
        assert ts.step(CFG, x, bad, DT, 0.0, G) == x
        assert ts.step(CFG, x, G, DT, bad, G) == x
        assert ts.step(CFG, x, G, bad, 0.0, G) == x
    assert ts.step(CFG, x, G, 0.0, 0.0, G) == x


def test_takeoff_ramp_raises_the_thrust_down_to_s_min_only():
    x = ts.initial_state(CFG)
    xs = [x := ts.takeoff_ramp(CFG, x, DT) for _ in range(400)]  # 4 s held on the floor
    assert xs[99].s == pytest.approx(1.0 - CFG.ramp_per_s * 1.0)
    assert min(y.s for y in xs) == CFG.s_min
    assert all(y.p_ss == pytest.approx(CFG.s0_std**2) and not y.valid for y in xs)  # relearns from lift-off
    assert ts.takeoff_ramp(CFG, x, math.nan) == x


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(1e-4, 0.5), st.floats(-1e3, 1e3)), min_size=1,
                max_size=60))
def test_state_stays_in_its_bounds_for_any_inputs(steps):
    x = ts.initial_state(CFG)
    for h, dt, v in steps:
        x = ts.step(CFG, x, h, dt, v, G)
        assert CFG.s_min <= x.s <= CFG.s_max
        assert CFG.var_min <= x.p_ss <= CFG.var_max
        assert x.p_vv > 0.0
        assert x.p_vs * x.p_vs <= x.p_vv * x.p_ss * (1 + 1e-9)
        assert all(math.isfinite(q) for q in (x.v_z, x.s, x.p_vv, x.p_vs, x.p_ss))


# ---- the tracker with an estimate: (TS5), (TS6) ---------------------------------------------------
D = PAPER_DESIGN
CURVE = ThrustCurve()
TRACKER = Tracker(D, CURVE, scale_bounds=(CFG.s_min, CFG.s_max))
coord = st.floats(-50.0, 50.0)
vec = st.tuples(coord, coord, coord)


def inside(U: float) -> st.SearchStrategy[float]:
    return st.floats(-U, U, exclude_min=True, exclude_max=True)


@settings(max_examples=500, deadline=None)
@given(
    p=vec, v=vec, rp=vec, rv=vec,
    a=st.tuples(inside(D.U[0]), inside(D.U[1]), inside(D.U[2])),
    roll=st.floats(-0.5, 0.5), pitch=st.floats(-0.5, 0.5), yaw=st.floats(-10.0, 10.0),
    s_hat=st.floats(0.0, 3.0),
)
def test_bounds_hold_with_any_estimate(p, v, rp, rv, a, roll, pitch, yaw, s_hat):
    """(33), (34), (39) hold for every state, reference inside the design and estimate (TS5); the 16-bit
    value is never clamped (TS6), and a vehicle whose thrust scale is the (clipped) estimate produces
    exactly T_r, up to the 16-bit rounding."""
    state = VehicleState(0.0, p, v, roll, pitch, yaw)
    cmd = TRACKER.command(RefSample(rp, rv, a), state, s_hat)
    assert cmd.fault is None
    assert abs(cmd.roll_r) <= D.eps_c
    assert abs(cmd.pitch_r) <= D.eps_c
    assert cmd.thrust_m_s2 <= D.thrust_limit_m_s2
    assert all(abs(u) <= U for u, U in zip(cmd.u, D.U, strict=True))
    assert not cmd.thrust16_clamped
    assert 0 < cmd.thrust16 <= 65535
    s_used = TRACKER.clip_scale(s_hat)
    produced = s_used * CURVE.normalized_thrust(cmd.thrust16)
    step = s_used * (CURVE.normalized_thrust(cmd.thrust16 + 1) - CURVE.normalized_thrust(cmd.thrust16))
    assert abs(produced - cmd.thrust_m_s2) <= step


def test_estimate_changes_only_the_16_bit_value():
    state = VehicleState(0.0, (0.1, -0.2, 0.05), (0.0, 0.1, -0.1), 0.01, -0.02, 0.3)
    ref = RefSample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.1, 0.0, -0.2))
    c1 = TRACKER.command(ref, state, 1.0)
    c9 = TRACKER.command(ref, state, 0.9)
    assert (c9.roll_r, c9.pitch_r, c9.thrust_m_s2, c9.u) == (c1.roll_r, c1.pitch_r, c1.thrust_m_s2, c1.u)
    assert CURVE.normalized_thrust(c9.thrust16) == pytest.approx(c1.thrust_m_s2 / 0.9, abs=2e-3)
    assert TRACKER.clip_scale(math.nan) == 1.0
    assert TRACKER.clip_scale(0.1) == CFG.s_min
    assert TRACKER.safe(None, 0.9).thrust16 == CURVE.thrust16(D.g / 0.9)[0]


def test_scale_bounds_that_would_clamp_are_refused():
    # thrust bound of (50) for this design is 12.45 m/s^2; full thrust 20.18: s_min must be >= 0.617
    with pytest.raises(ValueError, match="TS6"):
        check_scale_bounds(D, CURVE, 0.5, 1.2)
    with pytest.raises(ValueError, match="s_min <= 1"):
        check_scale_bounds(D, CURVE, 1.1, 1.2)
    check_scale_bounds(D, CURVE, 0.7, 1.5)
