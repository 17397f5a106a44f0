"""Setpoint rules, thrust lock, watchdog and reboot, timed in simulated time."""

from fsim_helpers import HOVER16, euler_deg, fly, hovering, make_vehicle
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.commander import Commander, WatchdogStage, apply_thrust_rules
from firmware_sim.params import CommanderParams
from protocols.setpoint import FirmwareSetpoint

P = CommanderParams()


@given(st.integers(0, 65535))
def test_thrust_floor_and_cap(raw):
    out = apply_thrust_rules(raw, P)
    if raw < 1000:
        assert out == 0
    elif raw > 60000:
        assert out == 60000
    else:
        assert out == raw


@given(st.lists(st.integers(0, 65535), min_size=1, max_size=20))
def test_thrust_lock_until_a_zero_setpoint(thrusts):
    c = Commander(P)
    seen_zero = False
    for i, raw in enumerate(thrusts):
        c.receive(FirmwareSetpoint(1.0, 2.0, 3.0, raw), 0.01 * i)
        seen_zero = seen_zero or apply_thrust_rules(raw, P) == 0
        active = c.active(0.01 * i)
        if seen_zero:
            assert active.thrust16 == apply_thrust_rules(raw, P)
        else:
            assert active.thrust16 == 0
        assert (active.roll_deg, active.pitch_deg, active.yaw_rate_deg_s) == (1.0, 2.0, 3.0)


def test_boot_lock_keeps_vehicle_on_floor_until_zero_thrust():
    v = make_vehicle(sensing="perfect")
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 50000), 1.0)
    assert v.truth.p_W[2] == 0.0
    assert v.motor_commands == (0, 0, 0, 0)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.02)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 50000), 1.0)
    assert v.truth.p_W[2] > 0.3  # took off: T = 26.6 N/kg... well above g


def test_thrust_rules_reach_the_motors():
    v = hovering()
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 65000), 0.02)
    assert v.control.thrust == 60000
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 999), 0.02)
    assert v.control.thrust == 0
    assert v.motor_commands == (0, 0, 0, 0)


def test_watchdog_level_out_then_lock_then_reboot():
    v = hovering()
    fly(v, FirmwareSetpoint(10.0, 0.0, 0.0, HOVER16), 0.3)
    t_last = v.t_s  # the last setpoint was received 10 ms before this
    t_last -= 0.01
    v.step(440)  # 0.45 s after the last setpoint: still obeying it
    assert v.watchdog_stage() is WatchdogStage.OK
    assert euler_deg(v)[0] > 9.0
    v.step(110)  # 0.56 s: the 25 Hz supervisor (every 40 ms) has decided the level-out
    assert v.watchdog_stage() is WatchdogStage.LEVEL_OUT
    v.step(560)  # 1.12 s: levelled, thrust kept
    assert abs(euler_deg(v)[0]) < 1.0
    assert v.control.thrust == HOVER16
    assert min(v.motor_commands) > 30000
    v.step(round((t_last + 1.99 - v.t_s) * 1000))
    assert not v.commander.locked
    v.step(60)  # 2.05 s: the 25 Hz supervisor (every 40 ms) has locked
    assert v.commander.locked
    assert v.watchdog_stage() is WatchdogStage.LOCKED
    assert v.motor_commands == (0, 0, 0, 0)
    # Locked: setpoints are ignored, even a zero-thrust one.
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.05)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.5)
    assert v.control.thrust == 0
    assert v.commander.ignored == 55
    # Reboot: unlocked, but the thrust lock is back.
    v.reboot()
    assert not v.commander.locked
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.1)
    assert v.control.thrust == 0
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.01)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.1)
    assert v.control.thrust == HOVER16


def test_no_lock_when_not_flying():
    v = make_vehicle(sensing="perfect")
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.1)
    v.step(5000)
    assert not v.commander.locked
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 50000), 0.5)
    assert v.truth.p_W[2] > 0.05


def test_new_setpoint_after_level_out_resumes():
    v = hovering()
    v.step(800)
    assert v.watchdog_stage() is WatchdogStage.LEVEL_OUT
    fly(v, FirmwareSetpoint(5.0, 0.0, 0.0, HOVER16), 1.0)
    assert v.watchdog_stage() is WatchdogStage.OK
    assert euler_deg(v)[0] > 4.5


def test_disarm_stops_motors_and_arm_restores():
    v = hovering()
    v.set_armed(False)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.1)
    assert v.motor_commands == (0, 0, 0, 0)
    v.set_armed(True)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.02)
    assert min(v.motor_commands) > 30000


def test_tumble_check_crashes_after_1s_of_low_acceleration_only_when_enabled():
    from firmware_sim.params import CommanderParams

    assert CommanderParams().tumble_check  # on by default, as in the firmware
    for enabled in (False, True):
        v = hovering(z=20.0, commander=CommanderParams(tumble_check=enabled))
        fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 15000), 0.9)  # ~0.3 g: sinking, not yet 1 s
        assert not v.commander.crashed
        fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 15000), 0.2)
        assert v.commander.crashed is enabled
        assert v.commander.tumbled is enabled
        assert not v.commander.locked  # Crashed, not Locked
    assert v.watchdog_stage() is WatchdogStage.CRASHED
    v = hovering(z=20.0, commander=CommanderParams(tumble_check=True))
    for _ in range(10):  # short low-thrust bursts of 0.5 s reset the timer
        fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 15000), 0.5)
        fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 50000), 0.2)
    assert not v.commander.crashed


def test_crashed_vehicle_ignores_setpoints_and_recovers_upright_on_arm():
    v = hovering(z=20.0)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 15000), 1.2)
    assert v.commander.crashed
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.5)
    assert v.control.thrust == 0
    assert v.motor_commands == (0, 0, 0, 0)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 3.0)  # falls to the floor
    assert v.truth.on_ground
    v.set_armed(False)
    v.set_armed(True)  # crash recovery: upright on the floor
    assert not v.commander.crashed
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16), 0.1)
    assert v.control.thrust == 0  # the thrust lock is back
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.01)
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 50000), 0.5)
    assert v.truth.p_W[2] > 0.05


def test_silence_after_a_zero_thrust_setpoint_still_locks_after_2s():
    """FW supervisor: "flying" = a motor above idle within the last 2 s, and the watchdog timeout is checked
    first, so stopping the motors and then going silent still locks."""
    v = hovering()
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 0.01)
    assert v.commander.flying()  # motors off, but within the 2 s debounce
    v.step(1900)
    assert not v.commander.locked
    v.step(200)
    assert v.commander.locked


def test_streaming_zero_thrust_lands_without_locking():
    v = hovering()
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 2.5)
    assert not v.commander.flying()
    v.step(3000)
    assert not v.commander.locked


def test_level_out_is_decided_at_25_hz():
    """A setpoint after the level-out has begun is obeyed from the next supervisor tick (<= 40 ms) on."""
    v = hovering()
    v.step(700)
    assert v.watchdog_stage() is WatchdogStage.LEVEL_OUT
    stages = []
    for _ in range(50):
        v.submit_setpoint(FirmwareSetpoint(5.0, 0.0, 0.0, HOVER16))
        v.step(1)
        stages.append(v.watchdog_stage())
    first_ok = stages.index(WatchdogStage.OK)
    assert 0 <= first_ok < 40
    assert all(s is WatchdogStage.OK for s in stages[first_ok:])
