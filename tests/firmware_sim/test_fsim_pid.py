"""The PID cascade, output for output, in firmware units."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.mixer import body_wrench, mix
from firmware_sim.params import AxisGains, PidGains
from firmware_sim.pid import (
    ControllerState,
    PidState,
    controller_reset,
    controller_step,
    pid_update,
    wrap_deg,
)

G = PidGains()
LEVEL = (0.0, 0.0, 0.0)


def step(state, sp=(0.0, 0.0, 0.0, 30000), att=LEVEL, gyro=LEVEL):
    return controller_step(state, G, *sp, att, gyro)


def test_first_step_matches_hand_computation():
    # Attitude PID: e = 5 deg, integral = 5 * 0.002 -> 6 * 5 + 3 * 0.01 = 30.03 deg/s.
    # Rate PID: e = 30.03, integral = 0.06006 -> 250 * 30.03 + 500 * 0.06006 = 7537.53 -> int16 7537.
    s, out = step(ControllerState(), sp=(5.0, 0.0, 0.0, 30000))
    assert out.roll == 7537
    assert out.pitch == 0
    assert out.yaw == 0
    assert out.thrust == 30000
    assert math.isclose(s.roll.integ, 0.01, rel_tol=1e-6)  # float32, as the firmware
    assert math.isclose(s.roll_rate.integ, 0.06006, rel_tol=1e-6)


def test_derivative_on_measurement_has_no_setpoint_kick():
    g = AxisGains(kp=2.0, ki=0.0, kd=1.0, i_limit=10.0)
    out_a, _ = pid_update(g, PidState(0.0, 0.0), 0.0, 0.0, 0.01)
    out_b, _ = pid_update(g, PidState(0.0, 0.0), 10.0, 0.0, 0.01)
    assert out_b - out_a == 20.0  # only kp * 10: a setpoint jump gives no D term
    out_c, _ = pid_update(g, PidState(0.0, 0.0), 0.0, 0.5, 0.01)
    assert math.isclose(out_c, -2.0 * 0.5 - 1.0 * 0.5 / 0.01)  # D = -kd * d(measured)/dt


def test_integral_is_clamped_to_i_limit():
    g = AxisGains(kp=0.0, ki=2.0, kd=0.0, i_limit=0.5)
    s = PidState()
    for _ in range(1000):
        out, s = pid_update(g, s, 10.0, 0.0, 0.01)
    assert s.integ == 0.5
    assert out == 1.0


def test_rate_pid_sees_minus_gyro_y_for_legacy_pitch():
    # Nose pitching up = negative body y rate (FLU) = positive legacy pitch rate: the rate PID opposes it.
    _, out = step(ControllerState(), gyro=(0.0, -10.0, 0.0))
    assert out.pitch < 0
    _, out = step(ControllerState(), gyro=(10.0, 0.0, 0.0))
    assert out.roll < 0


@given(
    st.floats(-180, 180), st.floats(-90, 90), st.floats(-1000, 1000), st.integers(1, 60000),
    st.tuples(st.floats(-180, 180), st.floats(-90, 90), st.floats(-180, 180)),
    st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(-2000, 2000)),
    st.integers(1, 20),
)
@settings(max_examples=300, deadline=None)
def test_outputs_clamped_and_integrals_bounded(roll, pitch, yawrate, thrust, att, gyro, n):
    s = ControllerState()
    for _ in range(n):
        s, out = step(s, (roll, pitch, yawrate, thrust), att, gyro)
        for v in (out.roll, out.pitch, out.yaw):
            assert isinstance(v, int)
            assert -32767 <= v <= 32767
        assert abs(s.roll.integ) <= 20.0
        assert abs(s.yaw.integ) <= 360.0
        assert abs(s.roll_rate.integ) <= 33.3
        assert abs(s.yaw_rate.integ) <= 166.7
        assert -180.0 <= s.yaw_desired_deg < 180.0


def test_zero_thrust_outputs_zero_and_resets():
    s = ControllerState()
    for _ in range(50):
        s, _ = step(s, (10.0, -5.0, 30.0, 30000), att=(1.0, 2.0, 3.0), gyro=(4.0, 5.0, 6.0))
    assert s.roll.integ != 0.0
    s, out = step(s, (10.0, -5.0, 30.0, 0), att=(1.0, 2.0, 33.0), gyro=(4.0, 5.0, 6.0))
    assert tuple(out) == (0, 0, 0, 0.0)
    assert s == controller_reset(1.0, 2.0, 33.0, (4.0, 5.0, 6.0))
    assert s.yaw_desired_deg == 33.0
    assert all(p.integ == 0.0 for p in s[:6])


def test_yaw_rate_mode_integrates_and_wraps():
    s = ControllerState(yaw_desired_deg=170.0)
    for _ in range(100):  # 0.2 s at 100 deg/s = +20 deg
        s, _ = step(s, (0.0, 0.0, 100.0, 30000), att=(0.0, 0.0, 170.0))
    # float32 integration (controller_pid.c): 100 steps of 0.2 deg off by float32 rounding, not by 1e-9
    assert math.isclose(s.yaw_desired_deg, -170.0, abs_tol=1e-3)
    assert s.yaw_desired_deg == np.float32(s.yaw_desired_deg)


def test_yaw_error_is_wrapped():
    # desired 179, measured -179: the short way is -2 deg (clockwise through 180), not +358.
    s = ControllerState(yaw=PidState(0.0, -179.0), yaw_desired_deg=179.0)
    s2, out = step(s, (0.0, 0.0, 0.0, 30000), att=(0.0, 0.0, -179.0))
    assert math.isclose(s2.yaw.integ, -2.0 * 0.002, rel_tol=1e-6)
    # yaw rate desired = 6 * -2 + 1 * -0.004 = -12.004 deg/s; rate PID 120 * -12.004 + 16.7 * -0.024008 = -1440.88
    # -> int16 -1440; control.yaw = +1440 (clockwise torque, see test_signs_through_mixer)
    assert out.yaw == 1440
    assert wrap_deg(190.0) == -170.0


def test_signs_through_mixer_and_geometry():
    def wrench(sp):
        _, out = step(ControllerState(), sp)
        f = [1e-6 * m for m in mix(out.thrust, out.roll, out.pitch, out.yaw)]
        return body_wrench(*f, 0.046, 0.005964552)

    _, tx, _, _ = wrench((5.0, 0.0, 0.0, 30000))
    assert tx > 0  # roll right side down = positive rotation about body x (FLU)
    _, _, ty, _ = wrench((0.0, 5.0, 0.0, 30000))
    assert ty < 0  # legacy pitch nose up = negative rotation about body y (FLU)
    _, _, _, tz = wrench((0.0, 0.0, 30.0, 30000))
    assert tz > 0  # yaw rate CCW seen from above = positive about body z (up)


def test_reset_sets_rate_pid_memory_to_zero_so_a_restart_kicks_on_the_gyro():
    """Firmware (attitude_pid_controller.c at 2a18fc29): the rate PIDs' previous measurement is 0 after a
    reset, so the first run after a restart has a D term of -kd * gyro / dt."""
    s = controller_reset(0.0, 0.0, 0.0, (100.0, 0.0, 0.0))
    assert s.roll_rate.prev_measured == 0.0
    _, out = step(s, (0.0, 0.0, 0.0, 30000), gyro=(100.0, 0.0, 0.0))
    # P = 250 * -100, I = 500 * -0.2, D = 2.5 * -100 / 0.002 = -125000: saturated at -32767
    assert out.roll == -32767
    _, out = step(s, (0.0, 0.0, 0.0, 30000), gyro=(1.0, 0.0, 0.0))
    f = np.float32  # the firmware's float32: 0.002f makes the D term -1249.9999, so -1500.9999 truncates to -1500
    expected = f(250) * f(-1.0) + f(2.5) * (f(-1.0) / f(0.002)) + f(500) * (f(-1.0) * f(0.002))
    assert out.roll == int(expected) == -1500
