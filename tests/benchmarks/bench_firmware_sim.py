"""Emulator figures for the closing note (run by hand, not collected by pytest):

    .venv/bin/python tests/benchmarks/bench_firmware_sim.py [--repeats 5] [--seconds 20]

1. Cost of one 1 kHz tick (physics + 500 Hz PID + mixer + motors [+ Loco + EKF]), in process,
   median over repeats of 20 s of simulated hover; perfect sensing and Loco.
2. Real-time factor in lockstep with a 100 Hz setpoint stream (one SET_ATTITUDE_TARGET per 10 ms step):
   a) in process (Endpoint.handle_datagram, no sockets) and b) the real CLI subprocess over loopback UDP
   with a lean client (encodes with pymavlink, waits for the LOCAL_POSITION_NED datagram of each step)
   and c) the same with a client that parses every reply with pymavlink. Target >= 20x.
3. CPU use of the CLI in real-time mode (speed 1), from /proc/<pid>/stat over a 5 s window: idle (no
   peer), and with a client streaming 100 Hz setpoints and reading the 100 Hz telemetry.
4. Behaviour figures: 5 deg roll step rise time / overshoot, hover altitude error over 10 s (perfect
   sensing), Loco position error of a still vehicle (default noise).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from step_response import roll_step  # noqa: E402

from firmware_sim.clock import ManualClock  # noqa: E402
from firmware_sim.link import UdpLink, parse_link_url  # noqa: E402
from firmware_sim.mavlink_endpoint import Endpoint  # noqa: E402
from firmware_sim.params import SimConfig  # noqa: E402
from firmware_sim.vehicle import Vehicle, quat_to_firmware_euler_deg  # noqa: E402
from protocols.mavlink_dialect import new_codec  # noqa: E402
from protocols.setpoint import FirmwareSetpoint  # noqa: E402
from protocols.thrust import ThrustCurve  # noqa: E402

HOVER16 = ThrustCurve().hover_thrust16
CLI = str(Path(sys.executable).with_name("firmware-sim"))
MSGID_LOCAL_POSITION_NED = 32


def hovering_vehicle(sensing: str, seed: int = 1, z: float = 1.0) -> Vehicle:
    cfg = SimConfig(sensing=sensing, start="airborne", start_position_m=(0.0, 0.0, z))
    v = Vehicle(cfg, np.random.default_rng(seed))
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(10)
    return v


def tick_cost_us(sensing: str, seconds: float, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        v = hovering_vehicle(sensing)
        sp = FirmwareSetpoint(0.5, -0.5, 5.0, HOVER16)
        n = round(seconds * 100)
        t0 = time.perf_counter()
        for _ in range(n):
            v.submit_setpoint(sp)
            v.step(10)
        out.append((time.perf_counter() - t0) / (n * 10) * 1e6)
    return statistics.median(out)


def setpoint_frames(n: int) -> list[bytes]:
    tx = new_codec(255, 190)
    frames = [bytes(tx.set_attitude_target_encode(0, 1, 1, 3, [1, 0, 0, 0], 0, 0, 0, 0).pack(tx))]
    for i in range(n):
        roll = math.radians(2.0 * math.sin(i / 50))
        q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
        frames.append(bytes(tx.set_attitude_target_encode(i, 1, 1, 3, q, 0, 0, 0.1, HOVER16 / 65535).pack(tx)))
    return frames


def rtf_in_process(seconds: float, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        v = Vehicle(SimConfig(start="airborne", start_position_m=(0.0, 0.0, 1.0)), np.random.default_rng(1))
        ep = Endpoint(v, UdpLink(parse_link_url("udpin:127.0.0.1:0")), ManualClock(), "lockstep")
        frames = setpoint_frames(round(seconds * 100))
        t0 = time.perf_counter()
        for f in frames:
            ep.handle_datagram(f)
        out.append(v.t_s / (time.perf_counter() - t0))
        ep.link.close()
    return statistics.median(out)


def start_cli(*args: str) -> tuple[subprocess.Popen, int]:
    p = subprocess.Popen([CLI, *args, "--insecure"], stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline().strip()
    return p, int(line.rsplit(":", 1)[1])


def stop_cli(p: subprocess.Popen) -> None:
    p.send_signal(signal.SIGTERM)
    p.wait(10)


def rtf_udp(seconds: float, repeats: int, parse: bool) -> float:
    from protocols.mavlink_dialect import new_codec as codec

    out = []
    for _ in range(repeats):
        p, port = start_cli("--listen", "udpin:127.0.0.1:0", "--start", "airborne", "--start-position", "0,0,1")
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        frames = setpoint_frames(round(seconds * 100))
        rx = codec(255, 190)
        addr = ("127.0.0.1", port)
        t0 = time.perf_counter()
        for f in frames:
            s.sendto(f, addr)
            while True:
                data = s.recv(2048)
                if parse:
                    msgs = rx.parse_buffer(data) or []
                    if any(m.get_msgId() == MSGID_LOCAL_POSITION_NED for m in msgs):
                        break
                elif data[0] == 0xFD and data[7] == MSGID_LOCAL_POSITION_NED and data[8] == 0 and data[9] == 0:
                    break
        el = time.perf_counter() - t0
        out.append(len(frames) * 0.01 / el)
        s.close()
        stop_cli(p)
    return statistics.median(out)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_realtime(window_s: float, with_client: bool) -> float:
    p, port = start_cli("--listen", "udpin:127.0.0.1:0", "--mode", "realtime", "--start", "airborne",
                        "--start-position", "0,0,1")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    frames = setpoint_frames(round(window_s * 100) + 200)
    time.sleep(0.5)
    c0, t0 = cpu_seconds(p.pid), time.monotonic()
    i = 0
    next_t = t0
    while time.monotonic() - t0 < window_s:
        if with_client:
            now = time.monotonic()
            if now >= next_t:
                s.sendto(frames[i], ("127.0.0.1", port))
                i += 1
                next_t += 0.01
            r, _, _ = select.select([s], [], [], max(0.0, next_t - time.monotonic()))
            if r:
                while True:
                    try:
                        s.recv(2048)
                    except BlockingIOError:
                        break
        else:
            time.sleep(0.05)
    used = cpu_seconds(p.pid) - c0
    el = time.monotonic() - t0
    s.close()
    stop_cli(p)
    return 100.0 * used / el


def behaviour_figures() -> None:
    v = hovering_vehicle("perfect")
    for _ in range(50):
        v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16))
        v.step(10)
    zs = []
    for _ in range(1000):
        v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, HOVER16))
        v.step(10)
        zs.append(v.truth.p_W[2] - 1.0)
    print(f"hover: max |z - z0| over 10 s (perfect sensing, thrust16 {HOVER16}) = {max(map(abs, zs)) * 1000:.2f} mm")
    f = roll_step(hovering_vehicle("perfect", z=50.0), HOVER16)
    print(f"roll step 5 deg: rise (10-90 %) {1000 * f.rise_s:.0f} ms, peak {f.peak_deg:.2f} deg at {f.t_peak_s:.2f} s "
          f"(overshoot {f.overshoot_pct:.1f} %), settling time 5 % band {f.settle_5pct_s:.2f} s, "
          f"2 % band {f.settle_2pct_s:.2f} s, value at 8 s {f.final_deg:.3f} deg")
    cfg = SimConfig(sensing="loco", start="airborne", start_position_m=(0.4, -0.3, 1.2))
    v = Vehicle(cfg, np.random.default_rng(3))
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(2000)
    e, ea = [], []
    for _ in range(3000):
        v.step(10)
        e.append(np.subtract(v.estimate.p_W, v.truth.p_W))
        ea.append(np.subtract(quat_to_firmware_euler_deg(*v.estimate.q_wxyz_WB),
                              quat_to_firmware_euler_deg(*v.truth.q_wxyz_WB)))
    e_a = np.array(e)
    print(f"Loco still vehicle (default noise {v.loco.params.range_noise_std_m} m, 30 s): error mean "
          f"{np.round(e_a.mean(0), 3).tolist()} m, std {np.round(e_a.std(0), 3).tolist()} m, "
          f"3D RMS {math.sqrt((e_a ** 2).sum(1).mean()):.3f} m, 95 % within "
          f"{np.percentile(np.linalg.norm(e_a, axis=1), 95):.3f} m; ranges rejected by the gate "
          f"{v.loco.rejected}/{v.loco.measured} (outliers injected {v.loco.outliers_injected}); attitude error std "
          f"(roll, pitch, yaw) {np.round(np.array(ea).std(0), 2).tolist()} deg")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, median of {a.repeats} runs")
    for sensing in ("perfect", "loco"):
        print(f"1 kHz tick cost ({sensing}): {tick_cost_us(sensing, a.seconds, a.repeats):.1f} us")
    print(f"lockstep RTF in process (loco, 100 Hz setpoints): {rtf_in_process(a.seconds, a.repeats):.1f}x")
    print(f"lockstep RTF over UDP, lean client (loco): {rtf_udp(a.seconds, a.repeats, parse=False):.1f}x")
    print(f"lockstep RTF over UDP, pymavlink-parsing client (loco): {rtf_udp(a.seconds, a.repeats, parse=True):.1f}x")
    print(f"realtime CPU use, idle (no peer): {cpu_realtime(5.0, False):.1f} % of one core")
    print(f"realtime CPU use, 100 Hz setpoints + telemetry: {cpu_realtime(5.0, True):.1f} % of one core")
    behaviour_figures()


if __name__ == "__main__":
    main()
