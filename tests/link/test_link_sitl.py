"""The sitl link against the real emulator process: handshake, lockstep, options, stopping the child."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from gcs.errors import LinkError
from gcs.link.mavlink_link import open_link
from gcs.link.sitl import SitlOptions, SitlProcess, start_sitl
from protocols.setpoint import encode_attitude_target
from protocols.vehicle_telemetry import world_state_from_local_position_ned

HOVER16 = 40621


def _gone(pid: int) -> bool:
    """No such process, or only a zombie waiting for its (new) parent to reap it."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ("Z", "X")


def _collect(link, n_types: dict[str, int], timeout_s: float = 3.0) -> list:
    """Poll until n_types[type] messages of each type arrived (or the timeout)."""
    got: list = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got += link.poll(0.05)
        if all(sum(m.get_type() == t for m in got) >= n for t, n in n_types.items()):
            break
    return got


def test_sitl_handshake_lockstep_setpoints_and_the_child_is_gone_after_close(tmp_path: Path):
    truth = tmp_path / "truth.csv"
    link = open_link("sitl", sitl_options=SitlOptions(seed=1, truth_log=str(truth)))
    proc = link.transport.process
    pid = proc.pid
    try:
        assert link.describe().startswith(f"sitl (firmware_sim pid {pid} at udp://127.0.0.1:")
        assert link.wait_heartbeat(5.0) == (1, 1)
        link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 0)  # unlock thrust
        for k in range(1, 6):
            link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, HOVER16), 10 * k)
        got = _collect(link, {"ATTITUDE": 6, "LOCAL_POSITION_NED": 6, "ATTITUDE_QUATERNION": 6})
    finally:
        link.close()
    att = [m.time_boot_ms for m in got if m.get_type() == "ATTITUDE"]
    pos = [m.time_boot_ms for m in got if m.get_type() == "LOCAL_POSITION_NED"]
    assert att == [10, 20, 30, 40, 50, 60]  # one lockstep step of 10 ms per setpoint
    assert pos == att
    assert link.stats.types_out["SET_ATTITUDE_TARGET"] == 6
    assert link.stats.bad_frames == 0
    assert link.stats.frames_lost == 0
    assert _gone(pid)
    assert proc.proc.returncode == 0  # stopped by SIGTERM, exited cleanly
    assert truth.read_text().startswith("t_s,x_m,")
    link.close()  # idempotent


def test_sitl_url_options_reach_the_emulator():
    with open_link("sitl?seed=4&start=airborne&sensing=perfect&start_position=0.5,-0.25,1.5&step_ms=20") as link:
        link.wait_heartbeat(5.0)
        link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 0)
        got = _collect(link, {"LOCAL_POSITION_NED": 1})
    lpn = next(m for m in got if m.get_type() == "LOCAL_POSITION_NED")
    assert lpn.time_boot_ms == 20
    p_W, _v_W = world_state_from_local_position_ned(lpn.x, lpn.y, lpn.z, lpn.vx, lpn.vy, lpn.vz)
    assert p_W == pytest.approx((0.5, -0.25, 1.5), abs=1e-3)


def test_range_noise_option_reaches_the_emulator_command_line():
    opts = SitlOptions().with_url_options({"range_noise_std": "0.3"})
    assert opts.range_noise_std_m == 0.3
    argv = opts.argv()
    assert argv[argv.index("--range-noise-std") + 1] == "0.3"
    assert "--range-noise-std" not in SitlOptions().argv()  # default: the emulator's own
    with pytest.raises(LinkError, match=r"range_noise_std -1.0 must be 0..10"):
        SitlOptions(range_noise_std_m=-1.0)
    with pytest.raises(LinkError, match=r"option range_noise_std='x' is not valid"):
        open_link("sitl?range_noise_std=x")


def test_sitl_options_are_checked():
    with pytest.raises(LinkError, match="mode 'fast' must be one of lockstep, realtime"):
        open_link("sitl?mode=fast")
    with pytest.raises(LinkError, match=r"option seed='x' is not valid"):
        open_link("sitl?seed=x")
    with pytest.raises(LinkError, match="start_position"):
        SitlOptions(start_position=(0.0, math.nan, 1.0))


def test_emulator_that_exits_before_ready_gives_its_stderr():
    t0 = time.monotonic()
    with pytest.raises(LinkError) as info:
        start_sitl(["--step-ms", "0"])
    assert time.monotonic() - t0 < 10
    message = str(info.value)
    assert "exited with code 2 before READY" in message
    assert "--step-ms 0 must be 1..1000" in message


def _fake_python(tmp_path: Path, body: str) -> str:
    """An executable standing in for sys.executable: runs ``body`` whatever the arguments."""
    script = tmp_path / "fake_python"
    script.write_text(f"#!{sys.executable}\n" + textwrap.dedent(body))
    script.chmod(0o755)
    return str(script)


def test_no_ready_line_times_out_and_the_child_is_stopped(tmp_path: Path):
    fake = _fake_python(tmp_path, """
        import sys, time
        print("warming up", file=sys.stderr, flush=True)
        time.sleep(60)
    """)
    t0 = time.monotonic()
    with pytest.raises(LinkError, match=r"no READY line within 0.5 s: warming up"):
        SitlProcess(SitlOptions(python=fake, ready_timeout_s=0.5))
    assert time.monotonic() - t0 < 4.0


def test_a_child_ignoring_sigterm_is_killed_after_the_grace_period(tmp_path: Path):
    fake = _fake_python(tmp_path, """
        import signal, time
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print("READY udp 127.0.0.1:9", flush=True)
        time.sleep(60)
    """)
    with SitlProcess(SitlOptions(python=fake)) as proc:
        assert proc.port == 9
        pid = proc.pid
        t0 = time.monotonic()
    assert 1.5 < time.monotonic() - t0 < 5.0
    assert proc.proc.returncode == -9
    assert _gone(pid)


def test_the_emulator_dies_with_a_killed_ground_station():
    code = textwrap.dedent("""
        import time
        from gcs.link.sitl import start_sitl
        t = start_sitl()
        print(t.process.pid, flush=True)
        time.sleep(60)
    """)
    gs = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        emulator_pid = int(gs.stdout.readline())
        assert not _gone(emulator_pid)
    finally:
        gs.kill()
        gs.wait()
        gs.stdout.close()
    deadline = time.monotonic() + 5
    while not _gone(emulator_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _gone(emulator_pid)


def test_udp_url_reaches_an_emulator_the_user_started():
    with SitlProcess(SitlOptions(seed=5)) as emulator, open_link(f"udp://127.0.0.1:{emulator.port}") as link:
        assert link.wait_heartbeat(5.0) == (1, 1)
        link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 0)
        got = _collect(link, {"ATTITUDE": 1})
        assert [m.time_boot_ms for m in got if m.get_type() == "ATTITUDE"] == [10]


def test_udpin_url_receives_an_emulator_that_connects_to_it():
    with open_link("udpin://127.0.0.1:0") as link:
        port = link.transport.local_address[1]
        child = subprocess.Popen(
            [sys.executable, "-m", "firmware_sim", "--connect", f"udpout:127.0.0.1:{port}", "--insecure"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            assert child.stdout.readline().startswith("READY udp 127.0.0.1:")
            assert link.wait_heartbeat(5.0) == (1, 1)
            link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 0)
            got = _collect(link, {"LOCAL_POSITION_NED": 1})
            assert [m.time_boot_ms for m in got if m.get_type() == "LOCAL_POSITION_NED"] == [10]
        finally:
            child.terminate()
            child.wait(5)
            child.stdout.close()
            child.stderr.close()
