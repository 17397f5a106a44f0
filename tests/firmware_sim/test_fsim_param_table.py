"""The MAVLink parameter table: names, values, validation, effect on the vehicle."""

import math

from fsim_helpers import make_vehicle
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.param_table import ParamTable
from firmware_sim.params import PidGains


def test_names_fit_mavlink_and_defaults_are_the_stock_values():
    t = ParamTable(make_vehicle())
    assert len(t) == 28
    assert all(len(n) <= 16 for n in t.names)
    assert len(set(t.names)) == len(t.names)
    g = PidGains()
    assert t.get("ATT_RLL_KP") == g.roll.kp == 6.0
    assert t.get("RATE_PIT_KD") == g.pitch_rate.kd == 2.5
    assert t.get("RATE_YAW_ILIM") == g.yaw_rate.i_limit == 166.7
    assert t.get("LOCO_RNG_STD") == 0.15  # the project default (docs/firmware_sim.md, "Loco precision")
    assert t.get("IMU_ACC_STD") == 0.05


def test_set_changes_only_that_value_and_reaches_the_vehicle():
    v = make_vehicle()
    t = ParamTable(v)
    before = {n: t.get(n) for n in t.names}
    assert t.set("RATE_RLL_KP", 200.0)
    assert v.gains.roll_rate.kp == 200.0
    assert t.set("LOCO_OUTL_PROB", 0.1)
    assert v.loco.params.outlier_prob == 0.1
    assert t.set("IMU_GYRO_STD", 0.0)
    assert v.config.estimator.gyro_noise_std_deg_s == 0.0
    after = {n: t.get(n) for n in t.names}
    changed = {n for n in t.names if before[n] != after[n]}
    assert changed == {"RATE_RLL_KP", "LOCO_OUTL_PROB", "IMU_GYRO_STD"}


@given(st.sampled_from(ParamTable(make_vehicle()).names), st.floats(allow_nan=True, allow_infinity=True))
def test_invalid_values_are_refused_and_change_nothing(name, value):
    v = make_vehicle()
    t = ParamTable(v)
    old = t.get(name)
    ok = t.set(name, value)
    if not math.isfinite(value) or value < 0.0 or (name == "LOCO_OUTL_PROB" and value > 1.0):
        assert not ok
        assert t.get(name) == old
    if ok:
        assert math.isclose(t.get(name), value)
    assert not t.set("NO_SUCH_PARAM", 1.0)
