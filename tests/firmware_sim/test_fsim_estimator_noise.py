"""The EKF's process noise per 1 ms tick, its covariance bound and initial uncertainty, as the firmware's
(estimator_kalman.c, kalman_core.c at crazyflie-firmware 2a18fc29), and the still-vehicle precision."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fsim_helpers import fly, make_vehicle, still_loco_errors

from firmware_sim.estimator import MAX_COVARIANCE, NavEkf, process_noise_per_tick
from firmware_sim.params import EstimatorParams
from protocols.setpoint import FirmwareSetpoint


def _ekf() -> NavEkf:
    return NavEkf(EstimatorParams(), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), 0.25, 9.81)


def test_process_noise_is_the_firmwares_per_tick_value():
    q = process_noise_per_tick(EstimatorParams(), 0.001)
    # position (0.5 dt^2)^2, velocity (0.5 dt)^2, z with 1.0, attitude (0.1 dt)^2, dt = 1 ms
    assert q[0] == pytest.approx((0.5e-6) ** 2)
    assert q[2] == pytest.approx((1e-6) ** 2)
    assert q[3] == pytest.approx((0.5e-3) ** 2)
    assert q[5] == pytest.approx((1e-3) ** 2)
    assert q[6] == pytest.approx((1e-4) ** 2)


def test_ten_ticks_of_noise_are_ten_times_one_tick_and_ten_times_less_than_one_10ms_step():
    a, b = _ekf(), _ekf()
    a.add_process_noise(10)
    for _ in range(10):
        b.add_process_noise(1)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-12)
    d_vel = a.P[3, 3] - EstimatorParams().initial_vel_std_m_s ** 2
    assert d_vel == pytest.approx(10 * (0.5e-3) ** 2)
    assert d_vel == pytest.approx((0.5 * 0.01) ** 2 / 10)  # the old once-per-10-ms noise was 10x larger


def test_initial_xy_uncertainty_is_100_m_bounded_to_10_m_at_the_first_tick():
    e = _ekf()
    assert e.P[0, 0] == 100.0**2
    assert e.P[2, 2] == 1.0
    e.add_process_noise(1)
    assert e.P[0, 0] == MAX_COVARIANCE
    assert e.P[1, 1] == MAX_COVARIANCE
    assert e.P[2, 2] == pytest.approx(1.0)
    assert np.all(e.P <= MAX_COVARIANCE)


def test_vehicle_adds_noise_for_every_tick_it_ran():
    v = make_vehicle(0, sensing="loco", start="airborne", start_position_m=(0.0, 0.0, 1.0))
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 1.0)
    # caught up at the last range update (every 5 ms) or prediction (every 10 ms) before 1000 ticks
    assert 990 <= v.ekf.noise_ticks <= 1000


def test_still_vehicle_precision_is_the_firmware_cores():
    """Firmware kalman core fed the same IMU and ranges (0.15 m range noise): 3D RMS 5.4 cm. Target: within 10 %."""
    rms = [math.sqrt((still_loco_errors(seed) ** 2).mean()) for seed in (0, 1, 2)]
    assert abs(float(np.median(rms)) - 0.054) <= 0.1 * 0.054, rms
