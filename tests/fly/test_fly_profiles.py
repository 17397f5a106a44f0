"""Flights with a vehicle profile: the preflight waits for the estimate, and the summary records the profiles."""

from __future__ import annotations

import json

from tests.fly.conftest import run_fly, summary


def test_loco_flight_waits_for_a_converged_estimate_and_records_the_profiles(paper_loco):
    proc, out = paper_loco
    assert proc.returncode == 0, proc.stderr
    s = summary(out)
    assert s["settings"]["vehicle_profile"] == "paper-2017"
    assert s["settings"]["sim_vehicle_profile"] == "paper-2017"
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    msgs = [e["message"] for e in events]
    conv = next(i for i, m in enumerate(msgs) if m.startswith("position estimate converged after"))
    assert conv < msgs.index("unlock")
    waited = float(msgs[conv].split("after ")[1].split(" s")[0])
    assert 0.49 <= waited <= 10.0


def test_gcs_assuming_paper_2017_flies_a_cf21plus(tmp_path):
    """The ground station keeps its mission's profile; the URL makes the emulator another vehicle."""
    out = tmp_path / "mismatch"
    proc = run_fly("missions/paper.yaml", out, "--perfect-sensing", "--link", "sitl?vehicle=cf21plus")
    assert proc.returncode == 0, proc.stderr
    s = summary(out)
    assert s["settings"]["vehicle_profile"] == "paper-2017"
    assert s["settings"]["sim_vehicle_profile"] == "cf21plus"
    assert s["completed"] is True
    # the tracker's thrust map is 4.7 % short of the cf21plus hover (40621 on a linear 0.12 N map): it sags
    # below the reference the whole flight, far more than the matched 0.35 of test_fly_lockstep
    assert s["iae_truth"] > 2.0
