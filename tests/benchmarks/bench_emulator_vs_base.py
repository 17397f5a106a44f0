"""Emulator speed, this tree against a baseline commit, side by side in one run (by hand, not collected):

    .venv/bin/python tests/benchmarks/bench_emulator_vs_base.py [--base 8090aa5] [--repeats 5] [--seconds 10]

The baseline is `git archive`d into a temporary folder; each figure alternates baseline and current runs
(subprocesses with the tree on PYTHONPATH) so a load change on the shared machine hits both alike:
1. cost of one 1 kHz tick in process (perfect sensing and Loco), median over repeats;
2. lockstep real-time factor over loopback UDP with a lean client (the CLI as `python -m firmware_sim`),
   median over repeats; then the ratio current / baseline.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TICK = r"""
import sys, time, numpy as np
from firmware_sim.params import SimConfig
from firmware_sim.vehicle import Vehicle
from protocols.setpoint import FirmwareSetpoint
from protocols.thrust import ThrustCurve
h = ThrustCurve().hover_thrust16
v = Vehicle(SimConfig(sensing=sys.argv[1], start="airborne", start_position_m=(0, 0, 1)), np.random.default_rng(1))
v.submit_setpoint(FirmwareSetpoint(0, 0, 0, 0)); v.step(10)
n = int(float(sys.argv[2]) * 100)
t = time.perf_counter()
for _ in range(n):
    v.submit_setpoint(FirmwareSetpoint(0.5, -0.5, 5.0, h)); v.step(10)
print((time.perf_counter() - t) / (n * 10) * 1e6)
"""

RTF = r"""
import math, socket, subprocess, sys, time
import protocols.mavlink_dialect  # noqa: F401
from protocols.mavlink_dialect import new_codec
from protocols.thrust import ThrustCurve
h = ThrustCurve().hover_thrust16
p = subprocess.Popen([sys.executable, "-m", "firmware_sim", "--listen", "udpin:127.0.0.1:0", "--start", "airborne",
                      "--start-position", "0,0,1"], stdout=subprocess.PIPE, text=True)
port = int(p.stdout.readline().strip().rsplit(":", 1)[1])
tx = new_codec(255, 190)
frames = [bytes(tx.set_attitude_target_encode(0, 1, 1, 3, [1, 0, 0, 0], 0, 0, 0, 0).pack(tx))]
for i in range(int(float(sys.argv[1]) * 100)):
    r = math.radians(2.0 * math.sin(i / 50))
    q = [math.cos(r / 2), math.sin(r / 2), 0.0, 0.0]
    frames.append(bytes(tx.set_attitude_target_encode(i, 1, 1, 3, q, 0, 0, 0.1, h / 65535).pack(tx)))
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0))
t0 = time.perf_counter()
for f in frames:
    s.sendto(f, ("127.0.0.1", port))
    while True:
        d = s.recv(2048)
        if d[0] == 0xFD and d[7] == 32 and d[8] == 0 and d[9] == 0:
            break
print(len(frames) * 0.01 / (time.perf_counter() - t0))
p.terminate(); p.wait(10)
"""


def run(tree: Path, code: str, *args: str) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree), MAVLINK20="1")
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=tree, env=env, capture_output=True, text=True,
                         timeout=600, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", default="8090aa5")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "archive", a.base], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} "
              f"(shared machine); baseline {a.base}, medians of {a.repeats}")
        figures = [("1 kHz tick, perfect sensing [us]", TICK, ("perfect", str(a.seconds))),
                   ("1 kHz tick, Loco + EKF [us]", TICK, ("loco", str(a.seconds))),
                   ("lockstep RTF over UDP, lean client [x]", RTF, (str(a.seconds),))]
        for label, code, args in figures:
            old, new = [], []
            for _ in range(a.repeats):
                old.append(run(base, code, *args))
                new.append(run(ROOT, code, *args))
            mo, mn = statistics.median(old), statistics.median(new)
            print(f"{label:40s} baseline {mo:8.2f}   current {mn:8.2f}   current/baseline {mn / mo:.3f}")


if __name__ == "__main__":
    main()
