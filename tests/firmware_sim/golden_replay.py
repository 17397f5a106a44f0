"""Replay the firmware's golden vectors (tests/data/firmware-pid-golden.json) through the emulator's PID and mixer.

The data: crazyflie-firmware at commit 2a18fc299d7b48cf094d26c38a79f33dec64b5d7, controllerPid and
powerDistribution + powerDistributionCap built as the firmware's Python bindings (its header gives units,
signs, rates and gains). Inputs are decimals the C code received as float32; we pass the same float32.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from firmware_sim.mixer import mix
from firmware_sim.params import PidGains
from firmware_sim.pid import ZERO_OUTPUT, controller_reset, controller_step

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "firmware-pid-golden.json"
CONTROL = ("control_roll", "control_pitch", "control_yaw", "control_thrust")
MOTORS = ("m1", "m2", "m3", "m4")


def load() -> dict:
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


def _f32_list(values: list[float]) -> list[float]:
    return np.asarray(values, dtype=np.float64).astype(np.float32).astype(np.float64).tolist()


def replay(case: dict, gains: PidGains | None = None) -> dict[str, np.ndarray]:
    """The emulator's outputs on the executed (even) ticks of one case, by output name."""
    g = gains or PidGains()
    inp = {k: _f32_list(v) for k, v in case["inputs"].items()}
    n = case["n_ticks"]
    state = controller_reset(inp["roll_deg"][0], inp["pitch_deg"][0], inp["yaw_deg"][0])
    latched = 0.0
    out_rows = []
    for k in range(n):
        att = (inp["roll_deg"][k], inp["pitch_deg"][k], inp["yaw_deg"][k])
        if k % 2 == 0:
            latched = inp["sp_thrust"][k]
            if latched == 0.0:
                state, out = controller_reset(*att), ZERO_OUTPUT
            else:
                gyro = (inp["gyro_x_deg_s"][k], inp["gyro_y_deg_s"][k], inp["gyro_z_deg_s"][k])
                state, out = controller_step(state, g, inp["sp_roll_deg"][k], inp["sp_pitch_deg"][k],
                                             inp["sp_yaw_rate_deg_s"][k], latched, att, gyro)
            out_rows.append((out.roll, out.pitch, out.yaw, out.thrust, *mix(out.thrust, out.roll, out.pitch, out.yaw)))
        elif latched == 0.0:  # the firmware resets on every tick whose latched thrust is 0
            state = controller_reset(*att)
    a = np.array(out_rows, dtype=np.float64)
    return {name: a[:, i] for i, name in enumerate(CONTROL + MOTORS)}


def mixer_only(case: dict) -> dict[str, np.ndarray]:
    """The emulator's mixer fed the firmware's own control outputs."""
    o = case["outputs"]
    rows = [mix(t, int(r), int(p), int(y)) for r, p, y, t in zip(*(o[c] for c in CONTROL), strict=True)]
    a = np.array(rows, dtype=np.float64)
    return {name: a[:, i] for i, name in enumerate(MOTORS)}


def differences(data: dict) -> dict[str, dict]:
    """Max |emulator - firmware| per output over every case, and the case where it happens."""
    worst: dict[str, dict] = {}
    for case in data["cases"]:
        mine = replay(case)
        for name in CONTROL + MOTORS:
            d = np.abs(mine[name] - np.asarray(case["outputs"][name], dtype=np.float64))
            m = float(d.max())
            if name not in worst or m > worst[name]["max"]:
                worst[name] = {"max": m, "case": case["name"], "tick": int(case["outputs"]["tick"][int(d.argmax())])}
    return worst


if __name__ == "__main__":
    data = load()
    n_exec = sum(len(c["outputs"]["tick"]) for c in data["cases"])
    print(f"{len(data['cases'])} cases, {sum(c['n_ticks'] for c in data['cases'])} ticks, {n_exec} executed ticks")
    for name, w in differences(data).items():
        print(f"{name:15s} max |diff| {w['max']:10.3f}  ({w['case']}, tick {w['tick']})")
