"""Power distribution: the legacy quad-X mixing and its cap."""

from itertools import pairwise

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.mixer import body_wrench, mix
from firmware_sim.motors import Motors, command_to_force_n
from protocols.thrust import motor_force_n


def test_known_mixing():
    assert mix(30000, 1000, 0, 0) == (29500, 29500, 30500, 30500)
    assert mix(30000, 0, 1000, 0) == (30500, 29500, 29500, 30500)
    assert mix(30000, 0, 0, 1000) == (31000, 29000, 31000, 29000)
    assert mix(30000, 1001, -1001, 0) == (29000, 30000, 31000, 30000)  # /2 truncates toward zero


def test_cap_subtracts_the_excess_from_all_four():
    m = mix(65000, 4000, 0, 0)  # raw 63000, 63000, 67000, 67000: excess 1465
    assert m == (61535, 61535, 65535, 65535)


@given(st.integers(0, 65535), st.integers(-32767, 32767), st.integers(-32767, 32767), st.integers(-32767, 32767))
@settings(max_examples=500)
def test_cap_properties(t, r, p, y):
    m = mix(t, r, p, y)
    assert all(0 <= v <= 65535 for v in m)
    rh, ph = int(r / 2), int(p / 2)
    raw = (t - rh + ph + y, t - rh - ph - y, t + rh - ph + y, t + rh + ph - y)
    if max(raw) > 65535:
        assert max(m) == 65535
    if min(raw) - max(0, max(raw) - 65535) >= 0:
        # nothing clamped at zero: the differences between motors (the attitude authority) are kept
        assert [a - b for a, b in pairwise(m)] == [a - b for a, b in pairwise(raw)]


def test_symmetric_forces_give_no_torque():
    thrust, tx, ty, tz = body_wrench(0.1, 0.1, 0.1, 0.1, 0.046, 0.006)
    assert abs(thrust - 0.4) < 1e-12
    assert abs(tx) < 1e-15
    assert abs(ty) < 1e-15
    assert abs(tz) < 1e-15


def test_motor_lag_is_first_order_with_tau():
    m = Motors(tau_s=0.03, dt_s=0.001)
    m.set_commands(40000, 40000, 40000, 40000)
    target = command_to_force_n(40000)
    assert target == motor_force_n(40000)
    for _ in range(30):  # one time constant
        m.step()
    assert abs(m.f1 / target - (1 - 0.36787944)) < 1e-6
    assert command_to_force_n(0) == 0.0
