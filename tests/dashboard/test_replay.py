"""`gcs replay` of a flight folder: the ticks the tlog allows, and the same entities as the live recording."""

from __future__ import annotations

import json
import math

import pytest
from rrd_read import rrd_rows

from gcs.cli import main
from gcs.dashboard.flight_dir import FlightDirError, load_flight_dir, read_tlog


def test_tlog_holds_three_frames_per_tick(flight_folder, flight):
    ids = [m.get_msgId() for _, m in read_tlog(flight_folder / "flight.tlog")]
    assert len(ids) == 3 * len(flight.ticks)
    assert ids[:3] == [30, 32, 82]  # ATTITUDE, LOCAL_POSITION_NED, SET_ATTITUDE_TARGET


def test_rebuilt_ticks_match_what_was_flown(flight_folder, flight):
    rec = load_flight_dir(flight_folder)
    assert len(rec.ticks) == len(flight.ticks)
    assert rec.flight.eps_d == pytest.approx(math.radians(5.0))
    assert rec.flight.waypoints_W[2] == pytest.approx((1.5, 2.0, 1.0), abs=1e-6)
    worst = {"p": 0.0, "att": 0.0, "cmd": 0.0, "u": 0.0}
    for a, b in zip(flight.ticks, rec.ticks, strict=True):
        same = ("tick", "phase", "thrust16", "saturated", "fault")
        assert [getattr(a, f) for f in same] == [getattr(b, f) for f in same]
        assert b.t_s == pytest.approx(a.t_s, abs=1e-9)
        assert b.vehicle_time_s == pytest.approx(a.vehicle_time_s, abs=1e-3)
        assert b.p_ref_W == pytest.approx(a.p_ref_W, abs=1e-12)
        assert b.eps_ref == pytest.approx(a.eps_ref, abs=1e-12)
        worst["p"] = max(worst["p"], math.dist(a.p_W, b.p_W))
        worst["att"] = max(worst["att"], abs(a.roll - b.roll), abs(a.pitch - b.pitch))
        worst["cmd"] = max(worst["cmd"], abs(a.roll_r - b.roll_r), abs(a.pitch_r - b.pitch_r))
        worst["u"] = max(worst["u"], *(abs(x - y) for x, y in zip(a.u, b.u, strict=True)))
        assert b.jitter_s == pytest.approx(a.jitter_s, abs=1.5e-6)  # the tlog's microsecond stamps
        assert math.isnan(b.compute_s)
    # MAVLink carries float32: the rebuilt state and commands agree to float32 precision
    assert worst["p"] < 1e-6
    assert worst["att"] < 1e-6
    assert worst["cmd"] < 1e-6
    assert worst["u"] < 1e-5


def test_gcs_replay_writes_the_same_entities_as_the_live_recording(flight_folder, live_rrd, rerun_home, tmp_path,
                                                                    capsys):
    out = tmp_path / "replay.rrd"
    assert main(["replay", str(flight_folder), "--rrd", str(out)]) == 0
    assert "replayed 2000 ticks, 4 events of cf1" in capsys.readouterr().out
    live, replayed = rrd_rows(live_rrd), rrd_rows(out)
    assert set(replayed) == set(live)
    assert replayed == live  # links.jsonl is in the folder, so even the link rows agree


def test_replay_defaults_to_a_file_in_the_folder_and_reports_bad_folders(flight_folder, rerun_home, tmp_path, capsys):
    assert main(["replay", str(flight_folder)]) == 0
    assert (flight_folder / "replay.rrd").stat().st_size > 10_000
    assert main(["replay", str(tmp_path / "nope")]) == 1
    assert "is not a folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "summary.json").write_text(json.dumps({"rate_hz": 100}))
    (empty / "plan.json").write_text((flight_folder / "plan.json").read_text())
    (empty / "flight.tlog").write_bytes(b"")
    with pytest.raises(FlightDirError, match="no SET_ATTITUDE_TARGET"):
        load_flight_dir(empty)
    (empty / "flight.tlog").write_bytes(b"\x00" * 8 + b"\x42" * 20)
    with pytest.raises(FlightDirError, match="damaged"):
        load_flight_dir(empty)
