"""flight.tlog: the real mavlogdump reads what the link wrote, with the same counts per type."""

from __future__ import annotations

import collections
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from link_helpers import vehicle_frames

from gcs.link.mavlink_link import open_link
from gcs.link.sitl import SitlOptions
from gcs.link.tlog import TlogRecord, TlogWriter, frame_length, read_tlog
from protocols.setpoint import encode_attitude_target

MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"
LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+: (\w+) \{")


def _mavlogdump_counts(path: Path) -> collections.Counter[str]:
    out = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--dialect", "common", str(path)],
        capture_output=True, text=True, timeout=60, check=True,
    ).stdout
    counts: collections.Counter[str] = collections.Counter()
    for line in out.splitlines():
        m = LINE.match(line)
        assert m, f"unexpected mavlogdump line {line!r}"
        counts[m.group(1)] += 1
    return counts


def test_a_sitl_session_in_the_tlog_matches_the_link_stats(tmp_path: Path):
    path = tmp_path / "flight.tlog"
    t_start_us = int(time.time() * 1e6)
    with open_link("sitl", tlog_path=path, sitl_options=SitlOptions(seed=2)) as link:
        link.wait_heartbeat(5.0)
        link.send_timesync()
        link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 0)
        for k in range(1, 30):
            link.send_attitude_target(encode_attitude_target(0.01, -0.02, 0.0, 0.1, 41000), 10 * k)
            link.service()
        deadline = time.monotonic() + 3
        while link.stats.types_in["LOCAL_POSITION_NED"] < 30 and time.monotonic() < deadline:
            link.poll(0.05)
        stats = link.stats
    t_end_us = int(time.time() * 1e6)
    expected = stats.types_in + stats.types_out
    assert stats.types_in["LOCAL_POSITION_NED"] == 30
    assert {"HEARTBEAT", "TIMESYNC", "SET_ATTITUDE_TARGET", "ATTITUDE"} <= set(expected)
    assert _mavlogdump_counts(path) == expected

    records = read_tlog(path)
    assert len(records) == stats.frames_in + stats.frames_out
    assert sum(len(r.frame) for r in records) == stats.bytes_in + stats.bytes_out
    assert all(t_start_us <= r.unix_time_us <= t_end_us for r in records)
    assert all(r.frame[0] == 0xFD for r in records)  # MAVLink 2 only, both directions


def test_writer_and_reader_round_trip(tmp_path: Path):
    frames = vehicle_frames(12)
    path = tmp_path / "x.tlog"
    with TlogWriter(path) as w:
        for i, f in enumerate(frames):
            w.write(f, 1_700_000_000_000_000 + i)
    assert read_tlog(path) == [TlogRecord(1_700_000_000_000_000 + i, f) for i, f in enumerate(frames)]
    assert [r.msgid for r in read_tlog(path)][:2] == [0, 30]  # HEARTBEAT, ATTITUDE
    assert frame_length(frames[1]) == len(frames[1])
    path.write_bytes(path.read_bytes()[:-3])
    with pytest.raises(ValueError, match="truncated frame"):
        read_tlog(path)


def test_the_tlog_is_complete_when_the_process_is_killed(tmp_path: Path):
    path = tmp_path / "killed.tlog"
    code = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from link_helpers import vehicle_frames
        from gcs.link.tlog import TlogWriter
        w = TlogWriter({str(path)!r})
        for i, f in enumerate(vehicle_frames(50)):
            w.write(f, 1_700_000_000_000_000 + i)
        print("written", flush=True)
        time.sleep(60)
    """)
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "written"
    finally:
        child.kill()
        child.wait()
        child.stdout.close()
    assert [r.frame for r in read_tlog(path)] == vehicle_frames(50)
    assert _mavlogdump_counts(path)["HEARTBEAT"] == 8


def test_every_frame_a_poll_returned_is_on_disk_when_the_poll_returns(tmp_path: Path):
    """A killed ground station keeps its tlog up to the last poll: the frames received in one poll are
    written with one flush at its end, the frames sent with one flush each (read back while the link is open)."""
    path = tmp_path / "flight.tlog"
    with open_link("sitl", tlog_path=path, sitl_options=SitlOptions(seed=3)) as link:
        link.wait_heartbeat(5.0)
        for k in range(1, 6):
            link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 10 * k)
            got = []
            give_up = time.monotonic() + 3
            while not got and time.monotonic() < give_up:
                got = link.poll(0.05)
            assert got
            on_disk = read_tlog(path)  # the file as the operating system has it, the writer still open
            assert len(on_disk) == link.stats.frames_in + link.stats.frames_out
            assert len(on_disk) >= len(got)
            assert {r.frame for r in on_disk[-len(got):]} == {bytes(m.get_msgbuf()) for m in got}
