"""`gcs fly --dashboard serve --web-port W --grpc-port G`: the web viewer on the ports given, and its URL printed."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _free() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_fly_dashboard_serve_uses_the_ports_given(rerun_home, tmp_path):
    web, grpc = _free(), _free()
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "fly", str(ROOT / "missions" / "paper.yaml"),
                        "--out", str(tmp_path / "f"), "--telemetry", "off", "--perfect-sensing",
                        "--dashboard", "serve", "--web-port", str(web), "--grpc-port", str(grpc)],
                       check=False, cwd=ROOT, capture_output=True, text=True, timeout=180,
                       env={**os.environ, "HOME": str(rerun_home)})
    assert r.returncode == 0, r.stderr
    url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
    assert f"web viewer: {url}" in r.stdout.splitlines()
