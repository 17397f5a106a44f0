"""MAVProxy (the real third-party ground station) run headless on loopback, for the tests that need a
view from outside the project: firmware_sim as a vehicle, pairing with a passphrase."""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

MAVPROXY = str(Path(sys.executable).with_name("mavproxy.py"))
MODULES = "link,signing,log,wp,param,mode,misc,cmdlong,battery,output"  # no terrain: it goes online


class Lines:
    """A process's output lines, read by a thread; ``wait_for`` a line containing a text."""

    def __init__(self, stream) -> None:
        self.q: queue.Queue = queue.Queue()
        self.all: list[str] = []
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream) -> None:
        for line in stream:
            self.q.put(line.rstrip("\n"))

    def wait_for(self, needle: str, timeout_s: float) -> str | None:
        """The first line from now on that contains needle, or None after timeout_s (a limit, not a wait)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.q.get(timeout=0.1)
            except queue.Empty:
                continue
            self.all.append(line)
            if needle in line:
                return line
        return None


def start_mavproxy(master: str, cwd: Path, home: Path, *extra: str) -> subprocess.Popen:
    """MAVProxy on ``master`` (e.g. ``udpout:127.0.0.1:PORT``), MAVLink 2, common dialect, no state files,
    HOME=home (its signing.keys and settings), text stdin/stdout (stderr merged)."""
    return subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master={master}", "--no-state", "--mav20", "--dialect=common",
         f"--default-modules={MODULES}", *extra],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=cwd,
        env=dict(os.environ, HOME=str(home)))
