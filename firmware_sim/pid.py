"""The firmware's PID cascade (controller_pid.c + attitude_pid_controller.c + pid.c), pure functions.

Firmware units throughout: angles in deg, rates in deg/s, outputs in int16 "PWM units", thrust on the
16-bit scale. Signs are the firmware's: roll positive = right side down, pitch in the legacy sign
(positive = nose up), yaw positive = counter-clockwise seen from above; the gyro is body FLU
(x forward, y left, z up) in deg/s, and the rate PID sees (gyro.x, -gyro.y, gyro.z).

One call of ``controller_step`` is one run of the firmware controller at 500 Hz (dt = 2 ms):

1. yaw-rate mode: yaw_desired += yaw_rate_setpoint * dt, wrapped to +-180 deg;
2. attitude PIDs (deg -> deg/s): roll, pitch on (desired - measured); yaw on the wrapped error;
3. rate PIDs (deg/s -> PWM units), outputs saturated to +-32767 and truncated to int16;
4. control.yaw = -yaw_rate_output; thrust passes through unchanged (no tilt compensation);
5. zero thrust: all outputs 0, every PID reset, yaw_desired = measured yaw.

Each PID (pid.c): P on the error; I = ki * integral(error dt) with the integral clamped to +-i_limit;
D = kd * (-(measured - previous measured) / dt), i.e. on the measurement (no derivative kick); the
D-term low-pass filters are off (stock). The functions return new state; nothing is mutated.
"""

from __future__ import annotations

from typing import NamedTuple

from firmware_sim.params import PID_DT_S, AxisGains, PidGains


class PidState(NamedTuple):
    """Memory of one PID."""

    integ: float = 0.0  # integral of the error [error unit * s], within +-i_limit
    prev_measured: float = 0.0  # measurement of the previous update [input unit]


class ControllerState(NamedTuple):
    """Memory of the whole cascade between two 500 Hz runs."""

    roll: PidState = PidState()
    pitch: PidState = PidState()
    yaw: PidState = PidState()
    roll_rate: PidState = PidState()
    pitch_rate: PidState = PidState()
    yaw_rate: PidState = PidState()
    yaw_desired_deg: float = 0.0  # integrated yaw setpoint, +-180 deg


class ControlOutput(NamedTuple):
    """What the controller hands to power distribution."""

    roll: int  # PWM units, int16
    pitch: int  # PWM units, int16
    yaw: int  # PWM units, int16; already negated (control.yaw = -yaw rate PID output)
    thrust: float  # 16-bit scale, passed through


ZERO_OUTPUT = ControlOutput(0, 0, 0, 0.0)


def wrap_deg(angle_deg: float) -> float:
    """Wrap to [-180, 180), like the firmware's capAngle for the yaw setpoint and error."""
    return (angle_deg + 180.0) % 360.0 - 180.0


def pid_update(
    g: AxisGains, s: PidState, desired: float, measured: float, dt: float = PID_DT_S, wrap: bool = False
) -> tuple[float, PidState]:
    """One update of one PID; returns (output, new state). wrap=True wraps error and D term (yaw)."""
    error = desired - measured
    delta = measured - s.prev_measured
    if wrap:
        error = wrap_deg(error)
        delta = wrap_deg(delta)
    integ = s.integ + error * dt
    lim = g.i_limit
    if integ > lim:
        integ = lim
    elif integ < -lim:
        integ = -lim
    out = g.kp * error + g.ki * integ - g.kd * delta / dt
    return out, PidState(integ, measured)


def _sat_int16(value: float, limit: float) -> int:
    if value > limit:
        value = limit
    elif value < -limit:
        value = -limit
    return int(value)  # C float -> int16 conversion truncates toward zero


def controller_reset(roll_deg: float, pitch_deg: float, yaw_deg: float, gyro_deg_s: tuple) -> ControllerState:
    """State after a reset at zero thrust: integrals 0, previous measurements = current, yaw_desired = yaw."""
    gx, gy, gz = gyro_deg_s
    return ControllerState(
        PidState(0.0, roll_deg),
        PidState(0.0, pitch_deg),
        PidState(0.0, yaw_deg),
        PidState(0.0, gx),
        PidState(0.0, -gy),
        PidState(0.0, gz),
        wrap_deg(yaw_deg),
    )


def controller_step(
    state: ControllerState,
    gains: PidGains,
    roll_sp_deg: float,
    pitch_sp_deg: float,
    yaw_rate_sp_deg_s: float,
    thrust16: float,
    attitude_deg: tuple,
    gyro_deg_s: tuple,
    dt: float = PID_DT_S,
) -> tuple[ControllerState, ControlOutput]:
    """One 500 Hz run of the firmware PID controller; returns (new state, control output).

    attitude_deg = (roll, pitch_legacy, yaw) of the estimate [deg]; gyro_deg_s = body FLU rates [deg/s].
    Setpoint: roll [deg], pitch [deg, legacy sign nose-up positive], yaw rate [deg/s, CCW positive],
    thrust16 after the commander's rules.
    """
    roll_m, pitch_m, yaw_m = attitude_deg
    if thrust16 == 0:
        return controller_reset(roll_m, pitch_m, yaw_m, gyro_deg_s), ZERO_OUTPUT
    yaw_des = wrap_deg(state.yaw_desired_deg + yaw_rate_sp_deg_s * dt)
    roll_rate_des, s_roll = pid_update(gains.roll, state.roll, roll_sp_deg, roll_m, dt)
    pitch_rate_des, s_pitch = pid_update(gains.pitch, state.pitch, pitch_sp_deg, pitch_m, dt)
    yaw_rate_des, s_yaw = pid_update(gains.yaw, state.yaw, yaw_des, yaw_m, dt, wrap=True)
    gx, gy, gz = gyro_deg_s
    u_roll, s_rr = pid_update(gains.roll_rate, state.roll_rate, roll_rate_des, gx, dt)
    u_pitch, s_pr = pid_update(gains.pitch_rate, state.pitch_rate, pitch_rate_des, -gy, dt)
    u_yaw, s_yr = pid_update(gains.yaw_rate, state.yaw_rate, yaw_rate_des, gz, dt)
    lim = gains.rate_output_limit
    out = ControlOutput(_sat_int16(u_roll, lim), _sat_int16(u_pitch, lim), -_sat_int16(u_yaw, lim), thrust16)
    return ControllerState(s_roll, s_pitch, s_yaw, s_rr, s_pr, s_yr, yaw_des), out
