"""Vehicle profiles, the battery and the disturbance inputs of the emulator (docs/firmware_sim.md)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from fsim_helpers import fly
from fsim_process import Client, Sim
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.battery import Battery, BatteryParams, open_circuit_voltage_v
from firmware_sim.cli import UsageError, main, parse_args
from firmware_sim.motors import MotorModel
from firmware_sim.params import DisturbanceParams, SimConfig
from firmware_sim.profiles import CF2X_P250_VMOTOR_TO_THRUST, vehicle_params, with_options
from firmware_sim.vehicle import Vehicle
from protocols.setpoint import FirmwareSetpoint
from protocols.thrust import THRUST16_MAX
from protocols.vehicle_profiles import get_profile

G = 9.81


def _airborne(profile: str, seed: int = 0, **vopts) -> Vehicle:
    vp = with_options(vehicle_params(profile), **vopts)
    cfg = SimConfig(vehicle=vp, sensing="perfect", start="airborne", start_position_m=(0.0, 0.0, 1.0))
    v = Vehicle(cfg, np.random.default_rng(seed))
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(10)
    return v


def _with(v: Vehicle, **cfg) -> Vehicle:
    from dataclasses import replace

    return Vehicle(replace(v.config, **cfg), np.random.default_rng(0))


def test_hover_commands_follow_each_profile_mapping():
    paper, plus = get_profile("paper-2017"), get_profile("cf21plus")
    assert paper.curve().hover_thrust16 == 40621  # the Förster curve at 31.66 g
    # cf21plus: linear force command, 65535 = 0.12 N per motor, 31.8 g: c = m g / 4 / 0.12 * 65535
    assert plus.curve().hover_thrust16 == round(0.0318 * G / 4 / 0.12 * THRUST16_MAX) == 42592
    assert plus.t_max_m_s2() == pytest.approx(4 * 0.12 / 0.0318)  # 15.09 m/s^2
    assert paper.t_max_m_s2() == pytest.approx(20.18, abs=0.005)


@pytest.mark.parametrize("profile", ["paper-2017", "cf21plus"])
def test_each_profile_hovers_at_its_own_hover_command(profile):
    """The emulator's physics and the protocols mapping agree: the hover command holds altitude."""
    v = _airborne(profile)
    h = get_profile(profile).curve(v.config.vehicle.mass_kg).hover_thrust16
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 2.0)
    z0 = v.truth.p_W[2]
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 2.0)
    assert abs(v.truth.p_W[2] - z0) < 0.01
    assert abs(v.truth.v_W[2]) < 0.01


def test_cf21plus_parameters_are_the_identified_ones():
    vp = vehicle_params("cf21plus")
    assert (vp.mass_kg, vp.ixx_kg_m2, vp.izz_kg_m2) == (0.0318, 16.8e-6, 29.8e-6)
    assert vp.torque_to_thrust_m == 0.0069929
    assert vp.motor_tau_s == pytest.approx(0.1259, abs=1e-4)
    assert vp.motor.compensated
    assert vp.battery.model == "lipo"
    assert vehicle_params("paper-2017").battery.model == "ideal"


def test_lipo_voltage_falls_with_charge_and_sags_under_load():
    ocv = [open_circuit_voltage_v(c / 20) for c in range(21)]
    assert ocv[0] == pytest.approx(3.0)
    assert ocv[-1] == pytest.approx(4.2)
    assert all(b > a for a, b in itertools.pairwise(ocv))
    b = Battery(BatteryParams(model="lipo"))
    idle = b.step((0.0, 0.0, 0.0, 0.0), 0.01)
    hover = b.step((0.078,) * 4, 0.01)
    assert idle - hover == pytest.approx((b.current_a - 0.1) * 0.15, rel=1e-3)  # (plus 10 ms of drain)
    assert 1.8 < b.current_a < 2.2  # about 2 A in hover: 250 mAh in about 7 minutes
    for _ in range(6000):  # one minute of hover
        b.step((0.078,) * 4, 0.01)
    assert b.charge == pytest.approx(1.0 - 60 * b.current_a / (250 * 3.6), rel=0.01)
    assert b.voltage_v < hover


@settings(max_examples=60, deadline=None)
@given(c=st.integers(1, THRUST16_MAX), v=st.floats(3.0, 4.2))
def test_compensation_keeps_the_mapped_force_while_the_battery_can(c, v):
    comp = MotorModel(full_force_n=0.12, compensated=True, vmotor_to_thrust=CF2X_P250_VMOTOR_TO_THRUST)
    raw = MotorModel(full_force_n=0.12, compensated=False, vmotor_to_thrust=CF2X_P250_VMOTOR_TO_THRUST)
    f_map = 0.12 * c / THRUST16_MAX
    f = comp.force(c, v)
    assert f <= f_map + 1e-12
    if comp.full_duty_force(v) >= f_map:
        assert f == pytest.approx(f_map)
    # without compensation the force grows with the battery voltage at the same command
    assert raw.force(c, v) <= raw.force(c, min(4.2, v + 0.1)) + 1e-12


def test_uncompensated_vehicle_sinks_as_the_battery_empties_and_compensated_holds():
    """Same hover command, a low battery: compensated (cf21plus) holds altitude, uncompensated sinks."""
    h = get_profile("cf21plus").curve().hover_thrust16
    out = {}
    for comp in (True, False):
        v = _airborne("cf21plus", compensated=comp, charge=0.15)
        fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 1.0)
        z0 = v.truth.p_W[2]
        fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 1.0)
        out[comp] = v.truth.p_W[2] - z0
    assert abs(out[True]) < 0.01
    assert out[False] < -0.1


def test_constant_force_accelerates_the_vehicle_by_f_over_m():
    v = _airborne("paper-2017")
    v = _with(v, disturbance=DisturbanceParams(force_W_n=(0.003, 0.0, 0.0)))
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(10)
    h = get_profile("paper-2017").curve().hover_thrust16
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 1.0)
    vx0 = v.truth.v_W[0]
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 1.0)
    # the attitude loop holds level; the push accelerates at F / m = 0.0948 m/s^2
    assert (v.truth.v_W[0] - vx0) / 1.0 == pytest.approx(0.003 / 0.03166, rel=0.05)


def test_mass_step_makes_the_vehicle_sink_at_the_step_time():
    v = _airborne("cf21plus")
    v = _with(v, disturbance=DisturbanceParams(mass_step_t_s=1.0, mass_step_kg=0.003))
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(10)
    h = get_profile("cf21plus").curve().hover_thrust16
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 0.98)
    assert abs(v.truth.v_W[2]) < 0.01
    assert v.body.mass == pytest.approx(0.0318)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, h), 0.52)
    assert v.body.mass == pytest.approx(0.0348)
    # a_z = g (m0 / m1 - 1) = -0.846 m/s^2 after the step: about -0.42 m/s after 0.5 s
    assert v.truth.v_W[2] == pytest.approx(G * (0.0318 / 0.0348 - 1) * 0.5, rel=0.1)


def test_cli_builds_the_profile_and_disturbances():
    o = parse_args(["--vehicle", "cf21plus", "--battery-compensation", "off", "--battery-charge", "0.5",
                    "--force", "0.001,0,0", "--gust", "0,0.002,0", "--gust-period", "3", "--mass-step", "4,0.002",
                    "--motor-gains", "1,1.02,0.98,1", "--ground-effect", "on"])
    vp, d = o.config.vehicle, o.config.disturbance
    assert vp.profile == "cf21plus"
    assert not vp.motor.compensated
    assert vp.battery.initial_charge == 0.5
    assert vp.motor_gains == (1.0, 1.02, 0.98, 1.0)
    assert vp.ground_effect
    assert d.force_W_n == (0.001, 0.0, 0.0)
    assert d.gust_W_n == (0.0, 0.002, 0.0)
    assert d.gust_period_s == 3.0
    assert (d.mass_step_t_s, d.mass_step_kg) == (4.0, 0.002)
    assert parse_args([]).config.vehicle.profile == "paper-2017"


@pytest.mark.parametrize(("args", "word"), [
    (["--vehicle", "cf3"], "--vehicle"),
    (["--motor-gains", "1,1,1"], "--motor-gains"),
    (["--mass-step", "x,1"], "--mass-step"),
    (["--battery-charge", "2"], "--battery-charge"),
    (["--force", "1,2"], "--force"),
])
def test_cli_refuses_bad_profile_options_in_one_line(args, word, capsys):
    with pytest.raises(UsageError):
        parse_args(args)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:")
    assert word in err
    assert "\n" not in err


def test_sys_status_reports_the_lipo_over_udp():
    """The real process: SYS_STATUS carries the sagging voltage, the current and the charge."""
    sim = Sim("--port", "0", "--vehicle", "cf21plus", "--sensing", "perfect", "--start", "airborne",
              "--battery-charge", "0.5")
    c = Client(sim.port)
    try:
        c.hello()
        c.step(thrust16=0)
        h = get_profile("cf21plus").curve().hover_thrust16
        status = None
        for _ in range(120):
            c.setpoint(thrust16=h)
            m = c.wait(("SYS_STATUS",), 0.2)
            status = m or status
        assert status is not None
        ocv = open_circuit_voltage_v(0.5)
        assert 1.5 < status.current_battery / 100 < 2.5  # cA: a hover draws about 2 A
        assert status.voltage_battery / 1000 == pytest.approx(ocv - status.current_battery / 100 * 0.15, abs=0.01)
        assert status.battery_remaining in (49, 50)
    finally:
        c.close()
        assert sim.stop() == 0


def test_ideal_battery_reports_unknown_current():
    v = _airborne("paper-2017")
    assert v.battery.voltage_v == 3.9
    assert v.battery.remaining_pct() == -1
    assert math.isfinite(v.battery.current_a)
