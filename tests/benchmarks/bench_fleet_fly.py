"""Fleet flight benchmark (run by hand: python tests/benchmarks/bench_fleet_fly.py [--sizes 1,2,4,8,16] [--repeats 1]).

`gcs fly FLEET.yaml --perfect-sensing --telemetry off` in lockstep for fleets of N vehicles (one emulator
process each, one runner thread each, one fleet clock), and prints per N: the whole command's wall time
(planning and emulator start included), the flight seconds flown (the longest vehicle's record, landing
included), the wall time per flight-second (< 1: faster than real time), the ratio to N = 1 run in the same
process, and the fleet clock's waits (sleep_until calls that waited for another vehicle). The fleets: N
vehicles on parallel hops, 0.6 m apart in y and 0.8 m in height (4 per layer), so the plan is quick and
the figure is the flying.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HEAD = """schema_version: 1
name: bench-{n}
fleet: {{separation_m: [0.12, 0.12, 0.3]}}
vehicles:
"""
TAIL = """limits: {eps_d_deg: 5, delta_g_over_g: 0.05, thrust_limit_m_s2: 20.18, g_m_s2: 9.81}
spline: {degree: 5, control_points: 12, constraint_mode: certified, refine: 4}
tracker:
  rate_hz: 100
  eps_c_deg: 8
  yaw_rate_deg_s: 0
  gains: {x: {k1: 1, k2: 2}, y: {k1: 1, k2: 2}, z: {k1: 2, k2: 3}}
flight: {hover_s: 2, thrust_scale: model}
vehicle: {mass_kg: 0.03166, start: airborne, floor_z_m: -1.0}
"""


def fleet_text(n: int) -> str:
    rows = []
    for i in range(n):
        y, z = 0.6 * (i % 4), 0.8 * (i // 4)
        rows.append(f"  - {{id: v{i + 1}, system_id: {i + 1}, waypoints: {{positions_m: [[0, {y:g}, {z:g}], "
                    f"[1, {y:g}, {z + 0.3:g}], [2, {y:g}, {z:g}]], times_s: [0, 5, 10]}}}}\n")
    return HEAD.format(n=n) + "".join(rows) + TAIL


def fly(path: Path, out: Path) -> tuple[float, dict, float]:
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gcs.cli", "fly", str(path), "--out", str(out), "--perfect-sensing",
                           "--telemetry", "off"], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"N fleet flight failed ({proc.returncode}): {proc.stdout[-800:]} {proc.stderr}")
    fleet = json.loads((out / "fleet.json").read_text())
    flown = max(max(end for _, end in json.loads((out / v["id"] / "summary.json").read_text())["phases_s"].values())
                + 0.5 for v in fleet["vehicles"])  # the last flown tick; the timeline starts 0.5 s before t = 0
    return wall, fleet, flown


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1,2,4,8,16")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start "
          "(other sessions share it)")
    print("  N  wall[s]  flown[s]  wall/flight-s  vs N=1  plan[s]  clock_waits  min_sep_scaled  cpu_gs[s]  cpu_emu[s]")
    base = None
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for n in sizes:
            path = root / f"fleet-{n}.yaml"
            path.write_text(fleet_text(n))
            runs = [fly(path, root / f"f{n}-{k}") for k in range(args.repeats)]
            wall = statistics.median(r[0] for r in runs)
            fleet, flown = runs[-1][1], runs[-1][2]
            per = wall / flown
            base = per if base is None else base
            seps = [p["measured_planned_estimate"]["scaled"] for p in fleet["pairs"]]
            print(f"{n:>3} {wall:>8.2f} {flown:>9.2f} {per:>14.3f} {per / base:>7.2f} "
                  f"{fleet['timing']['plan_time_s']:>8.2f} {fleet['timing']['lockstep_waits']:>12} "
                  f"{min(seps) if seps else float('nan'):>15.2f} {fleet['timing']['cpu_ground_station_s']:>10.2f} "
                  f"{fleet['timing']['cpu_emulators_s']:>11.2f}")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
