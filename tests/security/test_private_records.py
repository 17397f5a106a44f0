"""Flight folders 0700, their files 0600 whatever the umask; a key file inside a flight folder is refused."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

from tests.faults.fault_helpers import make_key
from tests.processes import ROOT


def _fly(out, *extra, umask=0):
    return subprocess.run([sys.executable, "-m", "gcs.cli", "fly", "missions/paper.yaml", "--out", str(out),
                           "--perfect-sensing", "--telemetry", "off", *extra], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=False, umask=umask)


def test_a_flight_folder_and_its_files_are_private_even_under_umask_000(tmp_path):
    out = tmp_path / "f"
    proc = _fly(out, umask=0)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o700
    files = sorted(p.name for p in out.iterdir())
    assert {"flight.tlog", "summary.json", "events.jsonl", "plan.json", "truth.csv"} <= set(files)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
    assert modes == dict.fromkeys(files, 0o600)
    assert not any(name.endswith(".key") or ".key." in name for name in files)  # no key in a record


def test_a_key_file_inside_the_flight_folder_is_refused_before_flying(tmp_path):
    out = tmp_path / "f"
    out.mkdir()
    key = make_key(out, "inside.key")
    proc = _fly(out, "--key", str(key))
    assert proc.returncode == 3
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "inside the flight folder" in lines[0]
    assert "Traceback" not in proc.stderr
    assert sorted(os.listdir(out)) == ["inside.key"]  # nothing flown, nothing written
