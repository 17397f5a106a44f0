"""A hand-started `firmware-sim` refuses unsigned commands by default: without --key-file it signs with a
generated key (its path on stderr, the file 0600 in a 0700 folder, removed at exit); --insecure is the
explicit way to accept unsigned commands. The attack from the issue (1 s of full thrust from another
local process, which took a keyless vehicle from z = 1.0 to 8.1 m) is refused and the vehicle never climbs."""

from __future__ import annotations

import socket
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np

from protocols.mavlink_dialect import new_codec
from tests.faults.fault_helpers import start_fly, summary
from tests.processes import ROOT, stop_with_stats
from tests.security.attack_helpers import send_counting_replies

EMU = ("--start", "airborne", "--start-position", "0,0,1", "--sensing", "perfect")


def start(*args: str) -> tuple[subprocess.Popen, int, str]:
    """firmware_sim exactly as typed by hand (no --insecure added); (process, port, its stderr line)."""
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim", "--listen", "udpin:127.0.0.1:0", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    said = proc.stderr.readline()
    ready = proc.stdout.readline().split()
    assert ready[:2] == ["READY", "udp"], (ready, said)
    return proc, int(ready[2].rsplit(":", 1)[1]), said


def full_thrust_for(port: int, n: int = 100) -> tuple[int, int]:
    """n unsigned full-thrust setpoints, 10 ms apart (1 s), from another local socket; (sent, datagrams back)."""
    plain = new_codec(255, 190)
    full = (bytes(plain.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 1.0).pack(plain))
            for _ in range(n))  # encoded as sent: each with the next sequence number
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        return send_counting_replies(sock, full, ("127.0.0.1", port), 0.01)


def test_by_default_a_generated_key_refuses_full_thrust_from_another_process(tmp_path):
    truth = tmp_path / "truth.csv"
    proc, port, said = start(*EMU, "--mode", "realtime", "--truth-log", str(truth))
    key = Path(said.split("generated key ", 1)[1].split()[0])
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    assert stat.S_IMODE(key.parent.stat().st_mode) == 0o700
    try:
        sent, got = full_thrust_for(port)
    finally:
        stats = stop_with_stats(proc)
    assert proc.returncode == 0
    assert stats["setpoints"] == 0
    assert sent == 100
    assert stats["sig_refused"] == sent
    assert stats["signing"]["unsigned_rejected"] == sent
    assert got == 0
    z = np.loadtxt(truth, delimiter=",", skiprows=1)[:, 3]
    assert z.max() <= 1.0 + 1e-6  # it never climbed (with no accepted setpoint it only falls)
    assert not key.parent.exists()  # the generated key is gone with the emulator


def test_insecure_is_the_explicit_way_to_take_unsigned_commands(tmp_path):
    proc, port, said = start(*EMU, "--mode", "realtime", "--insecure")
    assert "--insecure: MAVLink signing is off" in said
    try:
        sent, _ = full_thrust_for(port, 30)
    finally:
        stats = stop_with_stats(proc)
    assert stats["setpoints"] == sent
    assert stats["signing"] == {"enabled": False, "key_source": None}


def test_the_printed_key_path_flies_a_signed_mission(tmp_path):
    proc, port, said = start("--mode", "lockstep", "--start", "airborne", "--start-position", "0,0,0",
                             "--floor-z", "-1", "--sensing", "perfect")
    key = said.split("generated key ", 1)[1].split()[0]
    out = tmp_path / "f"
    try:
        fly = start_fly("missions/paper.yaml", out, "--link", f"udp://127.0.0.1:{port}", "--lockstep", "--key", key)
        stdout, stderr = fly.communicate(timeout=120)
    finally:
        stats = stop_with_stats(proc)
    assert fly.returncode == 0, (stdout[-1500:], stderr)
    s = summary(out)
    assert s["exit_reason"] == "completed"
    assert s["link_stats"]["signing"]["refused"] == 0
    assert stats["sig_refused"] == 0
    assert stats["signing"]["goodsig"] == s["link_stats"]["frames_out"]


def test_an_ephemeral_key_file_gets_no_timestamp_file_next_to_it_and_a_kept_one_does(tmp_path):
    """gcs fly's per-flight key lives in its private folder, which it removes at the end: the emulator given
    it with --key-ephemeral writes nothing there (a timestamp file written while the folder was removed once
    broke the removal, with a traceback, after a second Ctrl-C). A kept key still gets its timestamp file."""
    from protocols.signing import write_key_file
    from tests.processes import start_emulator

    for ephemeral in (True, False):
        folder = tmp_path / ("ephemeral" if ephemeral else "kept")
        folder.mkdir()
        key = folder / "sitl.key"
        write_key_file(key)
        proc, _where = start_emulator("--listen", "udpin:127.0.0.1:0", "--key-file", str(key),
                                      *(("--key-ephemeral",) if ephemeral else ()))
        assert stop_with_stats(proc) is not None
        assert proc.returncode == 0
        names = sorted(p.name for p in folder.iterdir())
        assert names == (["sitl.key"] if ephemeral else ["sitl.key", "sitl.key.ts-1-1.json"]), names


def test_key_ephemeral_without_a_key_file_is_a_one_line_error():
    proc = subprocess.run([sys.executable, "-m", "firmware_sim", "--listen", "udpin:127.0.0.1:0", "--key-ephemeral"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].endswith("give --key-file PATH or drop it")
