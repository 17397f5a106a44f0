"""`gcs plan FLEET.yaml` as a user runs it: a real process, exit codes, the plan files read back by scipy."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline

FLEET4 = Path("missions/fleet-4.yaml")


def run_gcs(*args):
    return subprocess.run([sys.executable, "-m", "gcs.cli", *args], capture_output=True, text=True, timeout=120,
                          check=False)


def test_plan_fleet4_writes_plans_that_scipy_reads_back_separated(tmp_path):
    out = tmp_path / "fleet"
    proc = run_gcs("plan", str(FLEET4), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "plan: certified after" in proc.stdout
    assert "OK: every pair is separated" in proc.stdout
    assert "cf1-cf2: scaled >= " in proc.stdout
    summary = json.loads((out / "fleet.json").read_text())
    assert summary["fleet_file_version"] == 1
    assert summary["report"]["ok"] is True
    assert summary["report"]["certified"] is True
    assert [v["id"] for v in summary["vehicles"]] == ["cf1", "cf2", "cf3", "cf4"]
    assert len(summary["report"]["pairs"]) == 6
    for p in summary["report"]["pairs"]:
        assert p["certified_min_scaled"] >= 1.0 - 1e-9
        assert p["dense_min_distance_m"] >= p["certified_min_distance_m"] - 1e-9
    # each vehicle's plan.json is the single plan file (docs/plan-file.md); scipy evaluates the curves
    t = np.linspace(0.0, 15.0, 15001)
    curves = {}
    for v in summary["vehicles"]:
        data = json.loads((out / v["plan"]).read_text())
        assert data["plan_file_version"] == 1
        assert data["report"]["dense_check"]["max_eps_deg"] <= 5.0 + 1e-9
        curves[v["id"]] = BSpline(np.array(data["knots"]), np.array(data["control_points"]), data["degree"])(t)
    r = np.array(summary["separation_m"])
    ids = list(curves)
    for i in range(4):
        for j in range(i + 1, 4):
            scaled = np.linalg.norm((curves[ids[j]] - curves[ids[i]]) / r, axis=1)
            assert scaled.min() >= 1.0 - 1e-9, (ids[i], ids[j], scaled.min())


def test_an_infeasible_fleet_exits_2_with_one_line_and_writes_nothing(tmp_path):
    text = FLEET4.read_text().replace("[0.5, 0, 1], [1.5, 0, 1]", "[0.5, 2, 1], [1.5, 0, 1]")  # cf2 meets cf1 at 5 s
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    out = tmp_path / "fleet"
    proc = run_gcs("plan", str(bad), "--out", str(out))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr
    assert "vehicles cf1 and cf2 must both be at waypoints at t = 5 s, 0.000 m apart" in proc.stderr
    assert not out.exists()


def test_a_fleet_refuses_the_sampled_mode():
    proc = run_gcs("plan", str(FLEET4), "--mode", "sampled")
    assert proc.returncode == 1
    assert "certified mode only" in proc.stderr


def test_vehicles_sharing_a_radio_they_do_not_fit_get_the_budget_line(tmp_path):
    text = FLEET4.read_text()
    for i in range(1, 5):
        text = text.replace(f"    system_id: {i}\n",
                            f"    system_id: {i}\n    link: {{url: 'serial:///dev/ttyUSB0?baud=57600'}}\n")
    shared = tmp_path / "shared.yaml"
    shared.write_text(text)
    proc = run_gcs("plan", str(shared))
    assert proc.returncode == 0, proc.stderr  # the plan itself is fine; flying it on that radio is not
    (line,) = [x for x in proc.stdout.splitlines() if x.startswith("WARNING: link budget")]
    assert "4 vehicles (cf1, cf2, cf3, cf4) at 100 Hz do not fit on the serial radio /dev/ttyUSB0 at 57600 baud" in line
    assert line.endswith("it carries 0 at 100 Hz; fly all 4 at tracker.rate_hz <= 10 (not even one vehicle fits at "
                         "this rate)")


def test_gcs_fly_refuses_one_link_for_a_whole_fleet(tmp_path):
    proc = run_gcs("fly", str(FLEET4), "--telemetry", "off", "--link", "udp://127.0.0.1:14550",
                   "--out", str(tmp_path / "f"))
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "--link 'udp://127.0.0.1:14550': a fleet mission gives each vehicle its own link" in proc.stderr
    assert not (tmp_path / "f").exists()
