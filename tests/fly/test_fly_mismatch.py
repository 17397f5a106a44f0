"""A vehicle that is not the model (docs/flight.md): the thrust-scale estimate, the tracking-error monitor,
landing on touchdown and the honest verdict, end to end with `gcs fly` and a real emulator process.

The ground station's vehicle.mass_kg is what it assumes; the emulator stays at 31.66 g. With mass_kg 0.0285
(the ground station 10 % light) its curve promises more normalized thrust than the vehicle gives: the
vehicle's thrust scale is s = 0.0285 / 0.03166 = 0.900. With 0.0348 (10 % heavy), s = 1.099."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.fly.conftest import run_fly, summary
from tests.processes import start_emulator_udp, stop

PAPER = Path("missions/paper.yaml")
SHORT = "tests/faults/short-hop.yaml"
MASS = 0.03166  # kg, the emulator's vehicle


def variant(tmp_path: Path, name: str, src: Path = PAPER, mass_kg: float = MASS, thrust_scale: str | None = None,
            max_err: float | None = None) -> str:
    text = src.read_text().replace("mass_kg: 0.03166", f"mass_kg: {mass_kg}")
    if mass_kg > MASS:  # the curve of a heavier vehicle gives less than 20.18 m/s^2 at full command: (4) refuses it
        text = text.replace("thrust_limit_m_s2: 20.18", f"thrust_limit_m_s2: {math.floor(2018 * MASS / mass_kg) / 100}")
    extra = "".join([f"\n  thrust_scale: {thrust_scale}" if thrust_scale else "",
                     f"\n  max_position_error_m: {max_err}" if max_err is not None else ""])
    text = text.replace("\nflight:\n  hover_s: 5", "\nflight:\n  hover_s: 5" + extra, 1)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return str(path)


def bounds_hold(s: dict) -> None:
    g = s["guarantees"]
    assert g["within_eps_c"] is True
    assert g["within_thrust_limit"] is True
    assert g["within_U"] is True
    assert g["max_abs_roll_r_deg"] <= g["eps_c_deg"] + 1e-9
    assert g["max_thrust_r_m_s2"] <= g["thrust_limit_m_s2"]


def test_ground_station_10_percent_light_flies_within_2x_matched_iae_with_the_estimate(paper_perfect, tmp_path):
    proc0, out0 = paper_perfect
    matched = summary(out0)
    assert proc0.returncode == 0, proc0.stderr
    out = tmp_path / "weak"
    proc = run_fly(variant(tmp_path, "weak", mass_kg=0.0285), out, "--perfect-sensing", "--telemetry", "off")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr
    s = summary(out)
    assert s["completed"] is True
    assert s["exit_reason"] == "completed"
    # without the estimate this flight's truth IAE is 32.9 (issue table); matched is 0.235
    assert s["iae_truth"] <= 2.0 * matched["iae_truth"], (s["iae_truth"], matched["iae_truth"])
    bounds_hold(s)
    est = s["thrust_scale"]
    assert est["mode"] == "estimate"
    assert abs(est["final"] - 0.0285 / MASS) < 0.01
    assert est["valid"] is True
    assert est["valid_at_s"] <= 1.5  # airborne start: converged in the first 1.5 s of tracking
    assert est["bounds"][0] <= est["range"][0] <= est["range"][1] <= est["bounds"][1]
    assert s["landing"]["touchdown_confirmed"] is True
    assert s["landing"]["after_slow_descent"] is False
    assert "COMPLETED (completed)" in proc.stdout
    assert f"thrust scale {est['final']:.4f} (valid)" in proc.stdout


def test_floor_start_of_a_vehicle_too_weak_to_lift_on_the_model_ramps_then_learns_before_tracking(tmp_path):
    """GS 10 % light from the floor: on the model's thrust the tracker's lambda_z / 2 at rest does not lift it
    (0.9 (g + 0.668) < g); the take-off ramp (TS7) raises the thrust until it lifts, then the filter learns."""
    out = tmp_path / "floor-weak"
    proc = run_fly(variant(tmp_path, "floor-weak", src=Path("missions/floor-start.yaml"), mass_kg=0.0285), out,
                   "--perfect-sensing", "--telemetry", "off")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr
    s = summary(out)
    assert s["completed"] is True
    est = s["thrust_scale"]
    assert est["valid_at_s"] < 0.0  # converged during the take-off and settle, before tracking
    assert abs(est["final"] - 0.0285 / MASS) < 0.01
    assert est["range"][0] >= est["bounds"][0]
    assert s["iae_truth"] < 0.35
    bounds_hold(s)


def test_ground_station_10_percent_heavy_without_the_estimate_trips_the_monitor_and_lands(tmp_path):
    out = tmp_path / "strong-model"
    mission = variant(tmp_path, "strong", mass_kg=0.0348, thrust_scale="model")
    proc = run_fly(mission, out, "--perfect-sensing", "--telemetry", "off")
    assert proc.returncode == 5, proc.stdout[-2000:] + proc.stderr
    s = summary(out)
    assert s["completed"] is False
    assert s["exit_reason"].startswith("aborted: tracking error")
    assert s["thrust_scale"]["mode"] == "model"
    assert s["thrust_scale"]["final"] is None
    mon = s["monitor"]
    assert mon["tripped"] is True
    assert mon["max_position_error_m"] == 0.5
    assert mon["trip"]["error_m"] > 0.5
    assert mon["trip"]["t_s"] < 15.0
    assert "track" in s["phases_s"]
    assert "hover" not in s["phases_s"]  # landed from where it was, not after the hover
    assert s["landing"]["touchdown_confirmed"] is True
    bounds_hold(s)  # the bounds held; the verdict is about the tracking error
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "failsafe" and "max_position_error_m" in e["message"] for e in events)
    truth = np.loadtxt(out / "truth.csv", delimiter=",", skiprows=1)
    assert abs(truth[-1, 3] - (-1.0)) <= 0.01  # on the floor when the motors stopped
    assert "NOT COMPLETED (aborted: tracking error" in proc.stdout


def test_a_flight_that_never_flew_has_null_figures_and_is_not_completed(tmp_path):
    out = tmp_path / "nothing"
    proc = run_fly(str(PAPER), out, "--link", "udp://127.0.0.1:9", "--connect-timeout", "1", "--telemetry", "off")
    assert proc.returncode != 0
    s = summary(out)
    assert s["completed"] is False
    assert s["iae"] is None
    assert s["max_position_error_m"] is None
    assert s["errors_m"]["z"]["max_abs"] is None
    for k in ("within_eps_c", "within_thrust_limit", "within_U", "max_abs_roll_r_deg", "max_thrust_r_m_s2"):
        assert s["guarantees"][k] is None, k
    assert s["landing"]["touchdown_confirmed"] is None
    assert "IAE 0.0000" not in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(("gs_floor", "how"), [(-0.7, ("estimate near the floor", "ground contact")),
                                               (-1.3, ("ground contact",))])
def test_a_wrong_floor_is_not_a_touchdown_the_vehicle_descends_until_contact(tmp_path, gs_floor, how):
    """The emulator's floor is z = -1; the ground station is told another one. -0.7: the landing ends
    0.3 m above the real floor, where the vehicle hovers (T_r near g): no touchdown; after the timeout it
    descends slowly to the real floor and confirms ground contact. -1.3: it sits on the real floor, 0.3 m
    above where it believes the floor is, and confirms ground contact once the descent is not followed."""
    emu, port = start_emulator_udp("--mode", "lockstep", "--step-ms", "10", "--start", "airborne",
                                   "--start-position", "0,0,0", "--floor-z", "-1", "--sensing", "perfect",
                                   "--truth-log", str(tmp_path / "truth.csv"))
    out = tmp_path / "f"
    mission = tmp_path / "wrong-floor.yaml"
    mission.write_text(Path(SHORT).read_text().replace("floor_z_m: -1.0", f"floor_z_m: {gs_floor}"))
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "gcs.cli", "fly", str(mission), "--out", str(out), "--link",
             f"udp://127.0.0.1:{port}", "--lockstep", "--unsigned", "--telemetry", "off"],
            capture_output=True, text=True, timeout=120, check=False)
    finally:
        stop(emu)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    s = summary(out)
    assert s["completed"] is True
    assert "descend" in s["phases_s"]  # the touchdown stage did not confirm: the slow descent did
    landing = s["landing"]
    assert landing["touchdown_confirmed"] is True
    assert landing["how"] in how
    assert landing["after_slow_descent"] is True
    assert "after a slow descent" in proc.stdout
    assert abs(landing["z_m"] - (-1.0)) <= 0.02  # confirmed on the real floor
    truth = np.loadtxt(tmp_path / "truth.csv", delimiter=",", skiprows=1)
    assert abs(truth[-1, 3] - (-1.0)) <= 0.01
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    warn = [e["message"] for e in events if e["kind"] == "warning" and "touchdown not confirmed" in e["message"]]
    assert len(warn) == 1
    z_then = float(warn[0].split("estimate z = ")[1].split(" m")[0])
    if gs_floor > -1.0:  # hovering above the real floor when a landing timer would have stopped the motors
        assert z_then > -1.0 + 0.05
    else:  # already on the real floor, but 0.3 m above the floor it was told
        assert abs(z_then - (-1.0)) <= 0.02


def test_a_vehicle_that_barely_descends_is_followed_down_to_the_floor_not_cut_in_the_air(tmp_path):
    """An upward force of 0.03 N (about 10 % of the weight, `sitl?force=`) and no estimate: the monitor lands
    it, but at the tracker's least thrust it comes down at a few cm/s. The descent goes on while it comes
    down, past the 20-odd seconds a timed slow descent would have given it, and the motors stop on the floor."""
    out = tmp_path / "push"
    mission = variant(tmp_path, "push", thrust_scale="model")
    proc = run_fly(mission, out, "--perfect-sensing", "--telemetry", "off", "--link", "sitl?force=0,0,0.03")
    assert proc.returncode == 5, proc.stdout[-2000:] + proc.stderr
    s = summary(out)
    assert s["monitor"]["tripped"] is True
    landing = s["landing"]
    assert landing["touchdown_confirmed"] is True
    assert landing["after_slow_descent"] is True
    descend = s["phases_s"]["descend"]
    assert descend[1] - descend[0] > 30.0  # a slow descent far longer than (height + 0.3) / 0.2 m/s + 10 s
    truth = np.loadtxt(out / "truth.csv", delimiter=",", skiprows=1)
    assert abs(truth[-1, 3] - (-1.0)) <= 0.01  # on the floor when the motors stopped
    assert s["completed"] is False
