"""Hover, step responses, signs and determinism of the 1 kHz vehicle model."""

import numpy as np
from fsim_helpers import HOVER16, euler_deg, fly, hovering, make_vehicle

from firmware_sim.params import SimConfig
from firmware_sim.vehicle import Vehicle
from protocols.setpoint import FirmwareSetpoint
from protocols.thrust import ThrustCurve


def roll_step_response(seconds: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    v = hovering()
    t0 = v.t_s
    ts, rolls = [], []
    for _ in range(round(seconds * 1000)):
        v.submit_setpoint(FirmwareSetpoint(5.0, 0.0, 0.0, HOVER16))
        v.step(1)
        ts.append(v.t_s - t0)
        rolls.append(euler_deg(v)[0])
    return np.array(ts), np.array(rolls)


def step_metrics(ts: np.ndarray, y: np.ndarray, target: float) -> tuple[float, float]:
    """(10-90 % rise time [s], overshoot [%])."""
    t10 = ts[np.argmax(y >= 0.1 * target)]
    t90 = ts[np.argmax(y >= 0.9 * target)]
    return t90 - t10, 100.0 * (y.max() - target) / target


def test_hover_thrust_holds_altitude_within_1cm_for_10s():
    v = hovering(z=1.0)
    assert not v.held
    zs = []
    for _ in range(1000):
        v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16))
        v.step(10)
        zs.append(v.truth.p_W[2])
    assert HOVER16 == ThrustCurve().hover_thrust16 == 40621
    assert max(abs(z - 1.0) for z in zs) < 0.01
    assert min(v.motor_commands) == max(v.motor_commands) == HOVER16


def test_roll_step_settles_with_documented_rise_and_overshoot():
    ts, roll = roll_step_response(3.0)
    rise, overshoot = step_metrics(ts, roll, 5.0)
    # Measured with the stock gains: rise 0.27 s, overshoot about 6 % (the slow attitude integrator).
    assert 0.15 < rise < 0.4
    assert 0.0 < overshoot < 12.0
    assert abs(roll[-500:].mean() - 5.0) < 0.15
    assert roll[-500:].std() < 0.05  # no oscillation (motor lag + 80 Hz gyro filter)


def test_lag_free_model_oscillates():
    """Why motors and gyro filter are modelled: without them the rate PID rings."""
    from firmware_sim.params import VehicleParams

    v = hovering(vehicle=VehicleParams(motor_tau_s=0.0005, gyro_lpf_hz=400.0))
    rolls = []
    for _ in range(1500):
        v.submit_setpoint(FirmwareSetpoint(5.0, 0.0, 0.0, HOVER16))
        v.step(1)
        rolls.append(euler_deg(v)[0])
    assert np.std(rolls[-500:]) > 0.2


def test_signs_of_roll_pitch_yaw_rate():
    v = hovering()
    fly(v, FirmwareSetpoint(5.0, 0.0, 0.0, HOVER16), 1.0)
    assert euler_deg(v)[0] > 4.5
    assert v.truth.v_W[1] < -0.3  # right side down: accelerates to the right = -y (world y is left)
    v = hovering()
    fly(v, FirmwareSetpoint(0.0, 5.0, 0.0, HOVER16), 1.0)
    assert euler_deg(v)[1] > 4.5  # legacy pitch: nose up positive
    assert v.truth.v_W[0] < -0.3  # nose up: accelerates backwards
    v = hovering()
    fly(v, FirmwareSetpoint(0.0, 0.0, 30.0, HOVER16), 2.0)
    yaw = euler_deg(v)[2]
    assert 50.0 < yaw < 62.0  # CCW from above, about 30 deg/s (lags the integrated setpoint)
    assert v.truth.omega_B[2] > 0.4


def test_take_off_from_floor_and_land_back():
    v = make_vehicle(sensing="perfect", start="floor", start_position_m=(0.5, -0.5, 0.0))
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.1)
    assert v.truth.on_ground
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 30000), 0.5)  # below hover thrust: stays on the floor
    assert v.truth.p_W == (0.5, -0.5, 0.0)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 48000), 1.0)
    assert v.truth.p_W[2] > 0.3
    assert not v.truth.on_ground
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 2.0)
    assert v.truth.on_ground
    assert v.truth.p_W[2] == 0.0
    assert v.truth.v_W == (0.0, 0.0, 0.0)


def test_airborne_start_is_held_until_first_nonzero_thrust():
    v = make_vehicle(sensing="perfect", start="airborne", start_position_m=(1.0, 2.0, 1.5))
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 1.0)
    assert v.truth.p_W == (1.0, 2.0, 1.5)
    assert v.held
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 1.0)
    assert not v.held
    assert abs(v.truth.p_W[2] - 1.5) < 0.01


def _flight(seed: int) -> tuple:
    cfg = SimConfig(sensing="loco", start="airborne", start_position_m=(0.0, 0.0, 1.0))
    v = Vehicle(cfg, np.random.default_rng(seed))
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.01)
    fly(v, FirmwareSetpoint(2.0, -1.0, 10.0, HOVER16 + 300), 2.0)
    return v.truth[1:], v.estimate[1:]


def test_same_seed_same_flight_bit_for_bit():
    a, b, c = _flight(7), _flight(7), _flight(8)
    assert a == b
    assert a[0] != c[0]  # another seed: other sensor noise, so another flight (control uses the estimate)
    assert a[1] != c[1]


def test_floor_height_is_configurable():
    v = make_vehicle(sensing="perfect", start="floor", start_position_m=(0.2, 0.3, 5.0), floor_z_m=-1.0)
    assert v.truth.p_W == (0.2, 0.3, -1.0)
    assert v.truth.on_ground
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.1)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 48000), 1.0)
    assert v.truth.p_W[2] > -0.7
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 2.0)
    assert v.truth.p_W[2] == -1.0  # lands on that floor, not at z = 0
    v = make_vehicle(sensing="perfect", start="airborne", start_position_m=(0.0, 0.0, -0.5), floor_z_m=-1.0)
    assert v.truth.p_W[2] == -0.5
