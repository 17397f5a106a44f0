"""What a new user meets first on the command line: --version, bad --out paths and a serial link without
pyserial, each refused with one line on stderr and a documented exit code, before any work is printed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "missions" / "paper.yaml"

# the child imports gcs with pyserial hidden: any `import serial` or find_spec("serial") fails
NO_PYSERIAL = """
import sys
class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name == "serial" or name.startswith("serial."):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return None
sys.meta_path.insert(0, _Hide())
from gcs.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _gcs(*args: str, code: str | None = None, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", code, *args] if code else [sys.executable, "-m", "gcs.cli", *args]
    return subprocess.run(cmd, check=False, cwd=cwd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_version_prints_the_installed_version():
    from importlib.metadata import version

    r = _gcs("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"gcs (flat-gcs) {version('flat-gcs')}"


def test_plan_out_into_a_missing_folder_fails_before_planning(tmp_path):
    r = _gcs("plan", str(PAPER), "--out", str(tmp_path / "missing" / "plan.json"))
    assert r.returncode == 1
    assert r.stdout == ""  # no report and no "OK" before the failure
    assert r.stderr.count("\n") == 1
    assert "--out" in r.stderr
    assert "does not exist; create it or choose another path" in r.stderr
    r = _gcs("plan", str(PAPER), "--out", str(tmp_path))
    assert r.returncode == 1
    assert "is a folder; give a file name" in r.stderr


def test_plan_out_into_an_existing_folder_writes_the_plan(tmp_path):
    r = _gcs("plan", str(PAPER), "--out", str(tmp_path / "plan.json"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "plan.json").stat().st_size > 1000


def test_serial_link_without_pyserial_fails_before_flying(tmp_path):
    r = _gcs("fly", str(PAPER), "--link", "serial:///dev/ttyUSB0?baud=57600", "--out", str(tmp_path / "f"),
             "--telemetry", "off", code=NO_PYSERIAL)
    assert r.returncode == 3
    assert "flying" not in r.stdout
    assert r.stderr.strip().count("\n") == 0
    assert "needs pyserial" in r.stderr
    assert "pip install 'flat-gcs[serial]'" in r.stderr
    assert not (tmp_path / "f").exists()  # nothing planned, nothing written


def test_fly_into_a_folder_that_cannot_be_made_exits_1(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    r = _gcs("fly", str(PAPER), "--out", str(blocker / "f"), "--telemetry", "off")
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0
    assert "cannot create the flight folder" in r.stderr
    assert "choose --out" in r.stderr
    assert "flying" not in r.stdout

