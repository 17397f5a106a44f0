"""SIGTERM and SIGHUP end every child process and server a command started (docs/faults.md, "Signals"),
and `gcs dashboard --serve --duration S` ends by itself after S seconds.

Each command runs as a user runs it (its own session); the test finds the children it started in /proc
before signalling it, then checks the command's exit code and that no child is left running."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.faults.fault_helpers import start_fly, summary, wait_for_phase
from tests.processes import ROOT, start_emulator_udp, stop_with_stats


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def children(pid: int) -> set[int]:
    """Every live descendant of pid (from /proc/*/stat)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
                if fields[0] != "Z":
                    parent[int(d.name)] = int(fields[1])
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, pp in parent.items() if pp == p}
        out |= kids
        todo += kids
    return out


def alive(pids: set[int]) -> set[int]:
    """Those of pids still running (not zombies)."""
    left = set()
    for p in pids:
        with contextlib.suppress(OSError, IndexError):
            if (Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z":
                left.add(p)
    return left


def wait_gone(pids: set[int], timeout_s: float = 10.0) -> set[int]:
    deadline = time.monotonic() + timeout_s
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive(pids)


def listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


def wait_for_children(proc: subprocess.Popen, n: int, timeout_s: float = 30.0) -> set[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        kids = children(proc.pid)
        if len(kids) >= n:
            return kids
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    raise AssertionError(f"{proc.args[:4]} started fewer than {n} children")


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    """HOME for the children, with Rerun analytics off."""
    from gcs.dashboard.target import rerun_binary

    h = tmp_path_factory.mktemp("home")
    subprocess.run([rerun_binary(), "analytics", "disable"], env={**os.environ, "HOME": str(h)},
                   capture_output=True, timeout=60, check=False)
    return h


def gcs(home: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "gcs.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "HOME": str(home), "PYTHONUNBUFFERED": "1"})


def wait_line(proc: subprocess.Popen, needle: str, timeout_s: float = 60.0) -> None:
    """Read the command's stdout until a line holds needle (it is then past its imports and serving)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        assert line, proc.communicate()
        if needle in line:
            return
    raise AssertionError(f"no {needle!r} from {proc.args[2:5]}")


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A flight that SIGTERM ended: it lands, writes its record, stops the emulator (and is replayed below)."""
    out = tmp_path_factory.mktemp("sig") / "f"
    proc = start_fly("missions/paper.yaml", out, "--perfect-sensing", "--telemetry", "off")
    wait_for_phase(out, "track", proc=proc)
    kids = children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    return out, proc.returncode, kids, stdout, stderr


def test_sigterm_lands_a_flight_writes_its_record_and_stops_the_emulator(flown):
    out, code, kids, stdout, stderr = flown
    assert kids  # the sitl emulator (at least)
    assert code == 130, (stdout[-1500:], stderr)  # EXIT_INTERRUPTED: landed on the signal, as on Ctrl-C
    s = summary(out)
    assert s["exit_reason"] == "interrupted: landed"
    assert "Traceback" not in stderr
    assert wait_gone(kids) == set()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_replay_serve_ends_its_web_viewer_server_on_a_signal(flown, home, sig):
    out = flown[0]
    web = _free_port()
    proc = gcs(home, "replay", str(out), "--serve", str(web), "--grpc-port", str(_free_port()))
    wait_line(proc, "serving on loopback")  # replayed, in its hold loop
    kids = children(proc.pid)
    assert kids
    assert listening(web)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 128 + sig, stderr
    assert f"terminated by {signal.Signals(sig).name}" in stderr
    assert "Traceback" not in stderr
    assert wait_gone(kids) == set()
    assert not listening(web)


def test_dashboard_serve_honours_duration_and_stops_its_server(home):
    web = _free_port()
    bus = _free_port()
    proc = gcs(home, "dashboard", "--serve", str(web), "--grpc-port", str(_free_port()), "--port", str(bus),
               "--duration", "2")
    kids = wait_for_children(proc, 1)
    try:
        _, stderr = proc.communicate(timeout=60)  # ends by itself (it used to keep serving)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert wait_gone(kids) == set()
    assert not listening(web)


def test_dashboard_serve_ends_its_server_on_sighup(home):
    web = _free_port()
    proc = gcs(home, "dashboard", "--serve", str(web), "--grpc-port", str(_free_port()), "--port", str(_free_port()))
    wait_line(proc, "dashboard: listening on the bus")
    kids = children(proc.pid)
    assert listening(web)
    time.sleep(1.0)  # let it open its bus session (a signal during an import ends it as an ImportError)
    proc.send_signal(signal.SIGHUP)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGHUP, stderr
    assert wait_gone(kids) == set()
    assert not listening(web)


def test_firmware_sim_ends_cleanly_on_sighup_with_its_stats():
    emu, _ = start_emulator_udp("--mode", "lockstep")
    emu.send_signal(signal.SIGHUP)
    emu.wait(10)
    assert emu.returncode == 0
    stats = stop_with_stats(emu)
    assert stats is not None
    assert stats["rx_messages"] == 0


def test_the_bridge_ends_cleanly_on_sighup_with_its_stats():
    from tests.processes import start_emulator, start_ready, stop

    emu, where = start_emulator("--crtp-udp", "127.0.0.1:0", "--start", "airborne", "--sensing", "perfect")
    try:
        bridge, _ = start_ready([sys.executable, "-m", "gcs.cli", "bridge", "crazyradio", "--uri", f"udp://{where}",
                                 "--listen", "udpin://127.0.0.1:0"])
        bridge.send_signal(signal.SIGHUP)
        bridge.wait(20)
        assert bridge.returncode == 0
        stats = stop_with_stats(bridge)
    finally:
        stop(emu)
    assert stats is not None
    assert stats["mavlink_in"] == 0
