"""Radio link figures: setpoint-to-vehicle latency and achievable rates over the serial link and the bridge.

    .venv/bin/python tests/benchmarks/bench_radio.py [--repeats 3] [--seconds 2] [--only udp serial bridge]

Latency = the moment the emulator applies a setpoint (its --setpoint-log, CLOCK_MONOTONIC, shared by every
process on the machine) minus the moment this script, acting as the ground station, sent it. Each setpoint
carries a unique thrust16 (thrust survives the wire exactly), so sends and arrivals are matched one by one.
Paths (the emulator runs in real time with perfect sensing, airborne):

- udp (baseline): MAVLink over loopback UDP straight to the emulator;
- serial BAUD: MAVLink over a pty with the emulator's throttled serial link (baud/10 B/s each way), the
  telemetry at the loop rate without ATTITUDE_QUATERNION (what the budget needs);
- bridge: MAVLink over UDP to `gcs bridge crazyradio`, cflib, CRTP over UDP to the emulator.

For each path and rate: setpoints delivered (%), latency median / p99 (ms), LOCAL_POSITION_NED received (Hz).
Median over --repeats runs; the ratio is against the udp baseline at the same rate.
"""

from __future__ import annotations

import argparse
import os
import select
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from protocols.mavlink_dialect import new_codec  # noqa: E402
from protocols.setpoint import encode_attitude_target  # noqa: E402
from tests.processes import start_ready, stop  # noqa: E402

THRUST0 = 30000  # unique thrust16 per setpoint: THRUST0 + i (all valid, none locked out after the first 0)


def _start_quiet(argv: list[str]) -> tuple[subprocess.Popen, str]:
    return start_ready(argv, stderr=subprocess.DEVNULL)


class _Udp:
    def __init__(self, where: str) -> None:
        host, port = where.removeprefix("udp://").rsplit(":", 1)
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.connect((host, int(port)))
        self.s.setblocking(False)

    def write(self, b: bytes) -> None:
        self.s.send(b)

    def fileno(self) -> int:
        return self.s.fileno()

    def read(self) -> bytes:
        try:
            return self.s.recv(65535)
        except BlockingIOError:
            return b""

    def close(self) -> None:
        self.s.close()


class _Pty:
    def __init__(self, path: str) -> None:
        import tty

        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)

    def write(self, b: bytes) -> None:
        os.write(self.fd, b)

    def fileno(self) -> int:
        return self.fd

    def read(self) -> bytes:
        try:
            return os.read(self.fd, 65535)
        except BlockingIOError:
            return b""

    def close(self) -> None:
        os.close(self.fd)


def _drive(port: _Udp | _Pty, rate_hz: float, seconds: float, stream: bool) -> tuple[dict[int, float], int, float]:
    """Send setpoints at rate_hz; returns ({thrust16: send time}, positions received, span of the sends)."""
    c = new_codec(255, 190)
    sent: dict[int, float] = {}
    positions = 0

    def pump(until: float) -> None:
        nonlocal positions
        while True:
            left = until - time.monotonic()
            if left <= 0:
                return
            if select.select([port], [], [], left)[0]:
                data = port.read()
                if not stream:
                    c.buf, c.buf_index = bytearray(), 0
                for m in c.parse_buffer(data) or []:
                    if m.get_type() == "LOCAL_POSITION_NED":
                        positions += 1

    port.write(c.heartbeat_encode(6, 8, 0, 0, 4).pack(c))
    pump(time.monotonic() + 0.5)
    zero = encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0)
    port.write(c.set_attitude_target_encode(0, 1, 1, zero.type_mask, list(zero.q_wxyz_ned), 0, 0, 0, 0).pack(c))
    pump(time.monotonic() + 0.2)
    positions = 0
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    n = int(seconds * rate_hz)
    for i in range(n):
        deadline = t0 + i * period
        pump(deadline)
        thrust = THRUST0 + i
        f = encode_attitude_target(0.0, 0.0, 0.0, 0.0, thrust)
        frame = c.set_attitude_target_encode(i, 1, 1, f.type_mask, list(f.q_wxyz_ned), 0, 0, 0, f.thrust01).pack(c)
        sent[thrust] = time.monotonic()
        port.write(frame)
    pump(t0 + n * period)
    span, received = time.monotonic() - t0, positions
    pump(time.monotonic() + 0.5)  # let the last setpoints arrive
    return sent, received, span


def _arrivals(path: Path) -> dict[int, float]:
    out: dict[int, float] = {}
    for line in path.read_text().splitlines()[1:]:
        t, *_rest, thrust = line.split(",")
        out.setdefault(int(thrust), float(t))
    return out


def run_once(kind: str, rate_hz: float, seconds: float, baud: int = 0) -> dict[str, float]:
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        splog = Path(tmp) / "setpoints.csv"
        base = [py, "-m", "firmware_sim", "--start", "airborne", "--start-position", "0,0,1", "--sensing", "perfect",
                "--setpoint-log", str(splog), "--insecure"]
        procs: list[subprocess.Popen] = []
        try:
            if kind == "udp":
                emu, where = _start_quiet([*base, "--mode", "realtime", "--listen", "udpin:127.0.0.1:0",
                                     "--attitude-hz", str(rate_hz), "--position-hz", str(rate_hz)])
                procs.append(emu)
                port: _Udp | _Pty = _Udp(where)
            elif kind == "serial":
                emu, where = _start_quiet([*base, "--mode", "realtime", "--serial", "pty", "--baud", str(baud),
                                     "--attitude-hz", str(rate_hz), "--position-hz", str(rate_hz),
                                     "--attitude-quaternion-hz", "0"])
                procs.append(emu)
                port = _Pty(where)
            else:
                emu, where = _start_quiet([*base, "--crtp-udp", "127.0.0.1:0"])
                procs.append(emu)
                br, url = _start_quiet([py, "-m", "gcs.cli", "bridge", "crazyradio", "--uri", f"udp://{where}",
                                  "--listen", "udpin://127.0.0.1:0"])
                procs.append(br)
                port = _Udp(url)
            try:
                sent, positions, span = _drive(port, rate_hz, seconds, stream=kind == "serial")
            finally:
                port.close()
        finally:
            for p in reversed(procs):
                stop(p)
        got = _arrivals(splog)
    lat = sorted((got[k] - t) * 1000.0 for k, t in sent.items() if k in got)
    return {
        "delivered_pct": 100.0 * len(lat) / max(1, len(sent)),
        "lat_med_ms": statistics.median(lat) if lat else float("nan"),
        "lat_p99_ms": lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else float("nan"),
        "pos_hz": positions / span,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--only", nargs="*", default=["udp", "serial", "bridge"])
    a = ap.parse_args()
    plan: list[tuple[str, str, float, int]] = []
    if "udp" in a.only:
        plan += [("udp", "udp (baseline)", r, 0) for r in (25, 50, 100, 200)]
    if "serial" in a.only:
        plan += [("serial", f"serial {b}", r, b) for b in (57600, 115200) for r in (25, 50, 100)]
    if "bridge" in a.only:
        plan += [("bridge", "bridge (cflib, CRTP/UDP)", r, 0) for r in (25, 50, 100, 200)]
    base: dict[float, float] = {}
    print(f"{'path':26} {'rate':>5} {'delivered':>9} {'lat med':>8} {'lat p99':>8} {'pos rx':>7} {'x udp':>6}")
    for kind, label, rate, baud in plan:
        runs = [run_once(kind, rate, a.seconds, baud) for _ in range(a.repeats)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        if kind == "udp":
            base[rate] = med["lat_med_ms"]
        ratio = med["lat_med_ms"] / base[rate] if base.get(rate) else float("nan")
        print(f"{label:26} {rate:5.0f} {med['delivered_pct']:8.1f}% {med['lat_med_ms']:6.2f}ms "
              f"{med['lat_p99_ms']:6.2f}ms {med['pos_hz']:5.1f}Hz {ratio:6.1f}", flush=True)


if __name__ == "__main__":
    main()
