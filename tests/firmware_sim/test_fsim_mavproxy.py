"""MAVProxy (a real third-party ground station, headless, loopback only) sees the emulator as a vehicle."""

import os
import queue
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from fsim_process import Sim

MAVPROXY = str(Path(sys.executable).with_name("mavproxy.py"))
MODULES = "link,signing,log,wp,param,mode,misc,cmdlong,battery,output"  # no terrain: it goes online


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Lines:
    def __init__(self, stream) -> None:
        self.q: queue.Queue = queue.Queue()
        self.all: list[str] = []
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream) -> None:
        for line in stream:
            self.q.put(line.rstrip("\n"))

    def wait_for(self, needle: str, timeout_s: float) -> str | None:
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


def test_mavproxy_connects_watches_and_reads_and_sets_parameters(tmp_path):  # 28 = 24 gains + 4 noise levels
    port = free_udp_port()
    env = dict(os.environ, HOME=str(tmp_path))
    mp = subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--mav20",
         "--dialect=common", f"--default-modules={MODULES}", "--cmd=watch HEARTBEAT ATTITUDE"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=env,
    )
    sim = None
    try:
        out = Lines(mp.stdout)
        assert out.wait_for("Waiting for heartbeat", 30) is not None
        sim = Sim("--connect", f"udpout:127.0.0.1:{port}", "--mode", "realtime", "--sensing", "perfect")
        assert out.wait_for("Detected vehicle 1:1", 20) is not None
        assert out.wait_for("HEARTBEAT {type : 2", 10) is not None  # MAV_TYPE_QUADROTOR
        assert out.wait_for("< ATTITUDE {time_boot_ms", 10) is not None
        assert out.wait_for("Received 28 parameters", 30) is not None
        mp.stdin.write("param show RATE_RLL_KD\n")
        mp.stdin.flush()
        line = out.wait_for("RATE_RLL_KD", 10)
        assert line is not None
        assert float(line.split()[-1]) == 2.5
        mp.stdin.write("param set RATE_RLL_KP 210\n")
        mp.stdin.flush()
        time.sleep(1.0)
        mp.stdin.write("param fetch\n")  # re-read everything from the vehicle
        mp.stdin.flush()
        assert out.wait_for("Received 28 parameters", 30) is not None
        mp.stdin.write("param show RATE_RLL_KP\n")
        mp.stdin.flush()
        line = out.wait_for("RATE_RLL_KP", 10)
        assert line is not None
        assert float(line.split()[-1]) == 210.0
    finally:
        if sim is not None:
            assert sim.stop() == 0
        mp.terminate()
        try:
            mp.wait(10)
        except subprocess.TimeoutExpired:
            mp.kill()
            mp.wait(5)
