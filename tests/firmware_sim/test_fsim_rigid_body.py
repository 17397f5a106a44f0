"""Rigid-body invariants: free fall, hover balance, torque-free rotation, ground contact, Lpf2p."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.filters import Lpf2p
from firmware_sim.rigid_body import RigidBody

M, IXX, IYY, IZZ, G = 0.03166, 16.57e-6, 16.66e-6, 29.26e-6, 9.81


def body(z: float = 10.0) -> RigidBody:
    b = RigidBody(M, IXX, IYY, IZZ, G)
    b.place((0.0, 0.0, z))
    b.on_ground = False
    return b


def test_free_fall_and_hover_balance():
    b = body()
    for _ in range(1000):
        b.step(0.0, 0.0, 0.0, 0.0, 0.001)
    assert math.isclose(b.vz, -G, rel_tol=1e-9)
    assert math.isclose(b.pz, 10.0 - 0.5 * G * 1.0, abs_tol=0.01)  # semi-implicit Euler: O(dt) error
    b = body()
    for _ in range(1000):
        b.step(M * G, 0.0, 0.0, 0.0, 0.001)
    assert abs(b.pz - 10.0) < 1e-9
    assert b.acc_B == (0.0, 0.0, G)  # accelerometer reads the specific force


@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20))
@settings(max_examples=50, deadline=None)
def test_torque_free_rotation_keeps_unit_quaternion_and_energy(wx, wy, wz):
    b = body()
    b.wx, b.wy, b.wz = wx, wy, wz
    e0 = IXX * wx * wx + IYY * wy * wy + IZZ * wz * wz
    for _ in range(500):
        b.step(M * G, 0.0, 0.0, 0.0, 0.001)
    n = math.sqrt(b.qw**2 + b.qx**2 + b.qy**2 + b.qz**2)
    assert abs(n - 1.0) < 1e-12
    e1 = IXX * b.wx**2 + IYY * b.wy**2 + IZZ * b.wz**2
    assert abs(e1 - e0) <= 0.02 * e0 + 1e-12


def test_roll_torque_rolls_right_side_down():
    b = body()
    for _ in range(100):
        b.step(M * G, 1e-5, 0.0, 0.0, 0.001)
    assert math.isclose(b.wx, 1e-5 * 0.1 / IXX, rel_tol=1e-6)
    # body y axis (left) now points up: right side down
    y_up = 2.0 * (b.qy * b.qz + b.qw * b.qx)
    assert y_up > 0.0


def test_floor_holds_and_releases():
    b = RigidBody(M, IXX, IYY, IZZ, G)
    b.place((1.0, 2.0, 0.0), yaw_rad=0.5)
    for _ in range(100):
        b.step(0.9 * M * G, 1e-4, 0.0, 0.0, 0.001)  # not enough to lift; torques do not tip it over
    assert (b.px, b.py, b.pz) == (1.0, 2.0, 0.0)
    assert b.on_ground
    assert math.isclose(2 * math.atan2(b.qz, b.qw), 0.5)
    for _ in range(100):
        b.step(1.5 * M * G, 0.0, 0.0, 0.0, 0.001)
    assert b.pz > 0.0
    assert not b.on_ground


def test_gyro_filter_is_the_2_pole_butterworth():
    f = Lpf2p(1000.0, 80.0)
    assert math.isclose(f.b0 + f.b1 + f.b2, 1.0 + f.a1 + f.a2, rel_tol=1e-12)  # unity DC gain
    f.reset(3.0)
    assert math.isclose(f.apply(3.0), 3.0)
    # -3 dB at the cutoff: amplitude of a steady 80 Hz sine is 1/sqrt(2)
    f = Lpf2p(1000.0, 80.0)
    out = [f.apply(math.sin(2 * math.pi * 80 * k / 1000)) for k in range(2000)]
    assert abs(max(out[1000:]) - 1 / math.sqrt(2)) < 0.01
