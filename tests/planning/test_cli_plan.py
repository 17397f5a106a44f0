"""`gcs plan` as a user runs it: a real process, exit codes, the plan file read back by scipy."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline

PAPER = Path("missions/paper.yaml")


def run_gcs(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "gcs.cli", *args], capture_output=True, text=True, timeout=120, cwd=cwd, check=False
    )


def test_plan_paper_mission_writes_a_plan_scipy_can_evaluate(tmp_path):
    out = tmp_path / "plan.json"
    proc = run_gcs("plan", str(PAPER), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "OK: the plan meets every constraint" in proc.stdout
    assert "u_z" in proc.stdout
    data = json.loads(out.read_text())
    assert data["plan_file_version"] == 1
    for key in ("degree", "knots", "control_points", "waypoint_times", "report", "design"):
        assert key in data
    assert data["report"]["solve_time_s"] > 0
    assert data["report"]["dense_check"]["n_times"] >= 20000
    assert data["report"]["dense_check"]["max_eps_deg"] <= 5.0
    assert data["design"]["eps_c_deg"] == 8.0
    curve = BSpline(np.array(data["knots"]), np.array(data["control_points"]), data["degree"])
    waypoints = np.array([[0, 0, 0], [0.5, 2, 1], [1.5, 2, 1], [2, 0, 0]], dtype=float)
    np.testing.assert_allclose(curve(np.array(data["waypoint_times"])), waypoints, atol=1e-6)
    np.testing.assert_allclose(curve.derivative(1)(np.array([0.0, 15.0])), 0.0, atol=1e-6)
    np.testing.assert_allclose(curve.derivative(2)(np.array([0.0, 15.0])), 0.0, atol=1e-6)


def test_infeasible_mission_exits_2_with_one_line_and_no_traceback(tmp_path):
    far = "[[0, 0, 0], [20, 2, 1], [40, 2, 1], [50, 0, 0]]"
    text = PAPER.read_text().replace("[[0, 0, 0], [0.5, 2, 1], [1.5, 2, 1], [2, 0, 0]]", far)
    bad = tmp_path / "far.yaml"
    bad.write_text(text)
    proc = run_gcs("plan", str(bad), "--out", str(tmp_path / "plan.json"))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: ")
    assert "tilt limit" in lines[0]
    assert "more time between waypoints" in lines[0]
    assert not (tmp_path / "plan.json").exists()


def test_bad_mission_file_exits_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(PAPER.read_text().replace("eps_d_deg: 5", "eps_d_deg: 95"))
    proc = run_gcs("plan", str(bad))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "eps_d_deg" in proc.stderr
    missing = run_gcs("plan", str(tmp_path / "nope.yaml"))
    assert missing.returncode == 2
    assert "nope.yaml" in missing.stderr


def test_sampled_mode_that_violates_between_samples_exits_2():
    proc = run_gcs("plan", str(PAPER), "--mode", "sampled")
    assert proc.returncode == 2
    assert "VIOLATION: tilt bound" in proc.stdout


def test_an_end_time_that_rounds_above_tf_plans(tmp_path):
    """The issue's reproduction: times_s [0, 5, 10, 15.3] exited 2 with 'Singular matrix' (a refined Greville
    point 1 ulp above t_f). Now it plans, verifies, and the report names the solver and its duality gap."""
    mission = tmp_path / "late.yaml"
    mission.write_text(PAPER.read_text().replace("times_s: [0, 5, 10, 15]", "times_s: [0, 5, 10, 15.3]"))
    out = tmp_path / "plan.json"
    proc = run_gcs("plan", str(mission), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "clarabel Solved" in proc.stdout
    report = json.loads(out.read_text())["report"]
    assert report["solver"] == "clarabel"
    assert report["solver_status"] == "Solved"
    assert 0.0 <= abs(report["duality_gap"]) <= 1e-8
    assert json.loads(out.read_text())["knots"][-1] == 15.3
