"""Output for output with the Crazyflie firmware: every case and every tick of tests/data/firmware-pid-golden.json.

The file holds inputs and outputs of the firmware's own controllerPid and power distribution
(crazyflie-firmware at commit 2a18fc299d7b48cf094d26c38a79f33dec64b5d7, built as its Python bindings),
36 cases, 26,000 ticks: constant setpoints, still and rotating states, thrust-zero resets with a non-zero
gyro at the restart, yaw wrap, integrator and output saturation, smooth trajectories. Its motor commands
are before battery compensation (motors.c is not in the bindings), so they are compared with the mixer's.
"""

from __future__ import annotations

import numpy as np
import pytest
from golden_replay import CONTROL, MOTORS, load, mixer_only, replay

from firmware_sim.params import PidGains

DATA = load()
CASES = DATA["cases"]


def test_the_file_is_the_one_described_and_its_gains_are_the_emulators():
    h = DATA["header"]
    assert "2a18fc299d7b48cf094d26c38a79f33dec64b5d7" in h["source"]
    assert len(CASES) == h["n_cases"] == 36
    assert sum(c["n_ticks"] for c in CASES) == h["n_ticks_total"] == 26000
    g = PidGains()
    for name, axis in (("roll_attitude", g.roll), ("pitch_attitude", g.pitch), ("yaw_attitude", g.yaw),
                       ("roll_rate", g.roll_rate), ("pitch_rate", g.pitch_rate), ("yaw_rate", g.yaw_rate)):
        fw = h["pid_gains"][name]
        assert (axis.kp, axis.ki, axis.kd, axis.i_limit) == (fw["kp"], fw["ki"], fw["kd"], fw["integration_limit"])
        assert fw["kff"] == 0.0


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_controller_and_mixer_match_the_firmware_on_every_tick(case):
    mine = replay(case)
    fw = case["outputs"]
    assert len(mine["m1"]) == len(fw["tick"]) == case["n_ticks"] // 2
    for name in ("control_roll", "control_pitch", "control_yaw"):
        d = np.abs(mine[name] - np.asarray(fw[name], dtype=np.float64))
        assert d.max() <= 1, f"{name}: {int(d.max())} counts apart at tick {fw['tick'][int(d.argmax())]}"
    assert np.array_equal(mine["control_thrust"], np.asarray(fw["control_thrust"], dtype=np.float32).astype(float))
    for name in MOTORS:
        assert np.array_equal(mine[name], np.asarray(fw[name], dtype=np.float64)), name


def test_float32_model_is_exact_on_every_tick():
    """Stronger than the issue's 1-count target: the emulator's float32 controller equals the C code."""
    worst = dict.fromkeys(CONTROL + MOTORS, 0.0)
    for case in CASES:
        mine = replay(case)
        for name, w in worst.items():
            worst[name] = max(w, float(np.abs(mine[name] - np.asarray(case["outputs"][name])).max()))
    assert worst == dict.fromkeys(worst, 0.0)


def test_mixer_alone_reproduces_the_firmware_motor_commands():
    for case in CASES:
        mine = mixer_only(case)
        for name in MOTORS:
            assert np.array_equal(mine[name], np.asarray(case["outputs"][name], dtype=np.float64)), (case["name"], name)


def test_restart_cases_have_the_d_kick_the_firmware_has():
    """The reset cases restart with a non-zero gyro: the first tick after the restart is saturated by the
    D kick -kd * gyro / dt (rate PIDs' memory is 0 after a reset), and the emulator shows the same."""
    case = next(c for c in CASES if c["name"] == "reset_gap_even")
    fw, mine = case["outputs"], replay(case)
    i = fw["tick"].index(400)
    assert abs(fw["control_roll"][i]) == 32767
    assert mine["control_roll"][i] == fw["control_roll"][i]
