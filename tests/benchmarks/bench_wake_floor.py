"""This machine's floor for real-time loop jitter, side by side with the fleet's own figure (run by hand:
python tests/benchmarks/bench_wake_floor.py [--repeats 3] [--seconds 20] [--vehicles 8] [--fifo]).

The question it answers: how late does a loop that does nothing at all wake up on this machine? The
ground station's jitter (docs/fleet-flight.md "Real time": send time minus deadline) is that wake-up
lateness plus the tick's own work, so the floor is a lower bound on any ground station's p99 here.

The floor loop: one thread sleeping to absolute deadlines on a fixed grid with ``clock_nanosleep(CLOCK_MONOTONIC,
TIMER_ABSTIME)`` (through ctypes: no interpreter work between the kernel's wake-up and the reading but the
return from the call), lateness = ``time.monotonic()`` (the same clock) after the wake-up minus the deadline.
At 100 Hz (one vehicle's rate) and at N x 100 Hz (the rate at which an N-vehicle staggered fleet's ticks
fall, one every period / N).

Conditions, interleaved round by round (the machine's state drifts between minutes):
- ``idle``: nothing else of ours running;
- ``emulators``: N real-time emulators (``python -m firmware_sim --mode realtime``, no ground station: each
  steps its 1 kHz loop and sends its streams to no one);
- ``fleet``: during an N-vehicle real-time fleet flight (bench_fleet_fly.py's fleet and child process, the
  default tuning), the probe at 100 Hz from 6 s after the flight's process starts (emulators started and
  plan loaded) to 2 s before it ends; that flight's per-vehicle jitter p99 is printed beside it.

With ``--fifo`` (root or CAP_SYS_NICE), each probe is also run at SCHED_FIFO priority 10.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import bench_fleet_fly

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_LIBC = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
_LIBC.clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]


def floor_loop(rate_hz: float, seconds: float, fifo: bool = False, stop: threading.Event | None = None
               ) -> list[tuple[float, float]]:
    """(deadline, lateness [s]) of every wake-up of a loop that sleeps to absolute deadlines and does nothing."""
    if fifo:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    try:
        period = 1.0 / rate_hz
        t0 = time.monotonic()
        out: list[tuple[float, float]] = []
        ts = _Timespec()
        for k in range(1, int(seconds * rate_hz) + 1):
            if stop is not None and stop.is_set():
                break
            deadline = t0 + k * period
            frac, whole = math.modf(deadline)
            ts.tv_sec, ts.tv_nsec = int(whole), int(frac * 1e9)
            while _LIBC.clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) != 0:
                pass  # EINTR: sleep again to the same deadline
            out.append((deadline, time.monotonic() - deadline))
        return out
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def figures(late_s: list[float]) -> dict[str, float]:
    xs = sorted(late_s)
    n = len(xs)
    return {"n": n, "p50": xs[n // 2] * 1e3, "p99": xs[min(n - 1, int(n * 0.99))] * 1e3,
            "p999": xs[min(n - 1, int(n * 0.999))] * 1e3, "max": xs[-1] * 1e3}


def start_emulators(n: int) -> list[subprocess.Popen[str]]:
    procs = []
    for i in range(n):
        p = subprocess.Popen([sys.executable, "-m", "firmware_sim", "--mode", "realtime", "--port", "0", "--insecure",
                              "--sysid", str(i + 1), "--start", "airborne"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        procs.append(p)
    for p in procs:
        line = p.stdout.readline() if p.stdout else ""
        if not line.startswith("READY"):
            raise SystemExit(f"an emulator did not start: {line!r}")
    return procs


def stop_emulators(procs: list[subprocess.Popen[str]]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait(timeout=10)


def during_fleet(root: Path, n: int, tag: str, fifo: bool) -> tuple[list[float], list[float]]:
    """The 100 Hz probe's lateness [s] during an n-vehicle real-time fleet flight, and that flight's per-vehicle
    jitter p99 [ms]."""
    path = root / f"fleet-{n}.yaml"
    path.write_text(bench_fleet_fly.fleet_text(n, 10.0))
    out = root / f"fleet-{tag}"
    got: list[tuple[float, float]] = []
    stop = threading.Event()
    probe = threading.Thread(target=lambda: got.extend(floor_loop(100.0, 600.0, fifo, stop)), daemon=True)
    started = time.monotonic()
    probe.start()
    fleet, _ = bench_fleet_fly.fly_realtime(path, out, "new")
    ended = time.monotonic()
    stop.set()
    probe.join()
    late = [x for d, x in got if started + 6.0 <= d <= ended - 2.0]
    p99 = [v["jitter_ms"]["p99"] for v in fleet["vehicles"] if v["jitter_ms"]["p99"] is not None]
    return late, p99


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0, help="each idle / emulators probe's length [s]")
    ap.add_argument("--vehicles", type=int, default=8)
    ap.add_argument("--fifo", action="store_true", help="also each probe at SCHED_FIFO 10 (needs root)")
    args = ap.parse_args()
    n = args.vehicles
    print(f"machine: {os.cpu_count()} cores, {os.uname().release}, load average {os.getloadavg()[0]:.1f} at start "
          "(other sessions share it)")
    print("lateness of a loop that only sleeps to absolute deadlines (ms); fleet: the flight's per-vehicle p99")
    print("round condition        policy   rate_hz      n    p50    p99   p999    max   fleet_p99_med  fleet_p99_worst")
    p99s: dict[str, list[float]] = {}
    fleet_p99s: list[float] = []
    policies = ["other", "fifo"] if args.fifo else ["other"]
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            rows: list[tuple[str, str, float, dict[str, float], str]] = []
            for policy in policies:
                for rate in (100.0, 100.0 * n):
                    f = figures([x for _, x in floor_loop(rate, args.seconds, policy == "fifo")])
                    rows.append(("idle", policy, rate, f, ""))
            emus = start_emulators(n)
            try:
                time.sleep(1.0)
                for policy in policies:
                    for rate in (100.0, 100.0 * n):
                        f = figures([x for _, x in floor_loop(rate, args.seconds, policy == "fifo")])
                        rows.append((f"{n} emulators", policy, rate, f, ""))
            finally:
                stop_emulators(emus)
            for policy in policies:
                late, p99 = during_fleet(Path(tmp), n, f"{r}-{policy}", policy == "fifo")
                fleet_p99s.append(statistics.median(p99))
                rows.append((f"{n}-vehicle fleet", policy, 100.0, figures(late),
                             f"{statistics.median(p99):13.2f}  {max(p99):15.2f}"))
            for cond, policy, rate, f, extra in rows:
                p99s.setdefault(f"{cond:<16} {policy:<6} {rate:>6.0f} Hz", []).append(f["p99"])
                print(f"{r:>5} {cond:<16} {policy:<6} {rate:>9.0f} {f['n']:>6} {f['p50']:>6.2f} {f['p99']:>6.2f} "
                      f"{f['p999']:>6.2f} {f['max']:>6.2f}  {extra}", flush=True)
    print(f"\nmedian over {args.repeats} interleaved rounds of the probe's p99 [ms] (each round's in brackets)")
    for key, xs in p99s.items():
        print(f"{key}  {statistics.median(xs):6.2f}  [" + " ".join(f"{x:.2f}" for x in xs) + "]")
    print(f"the fleet's median per-vehicle p99 [ms]: {statistics.median(fleet_p99s):.2f}  ["
          + " ".join(f"{x:.2f}" for x in fleet_p99s) + "]")
    print(json.dumps({"load_average_end": os.getloadavg()[0]}))


if __name__ == "__main__":
    main()
