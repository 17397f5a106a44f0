"""What the fleet dashboard costs a fleet flight (run by hand: python tests/benchmarks/bench_fleet_dashboard.py
[--sizes 2,4,8] [--repeats 3]).

Per fleet size N (bench_fleet_fly.py's fleets: parallel hops, quick to plan), `gcs fly FLEET.yaml
--perfect-sensing --telemetry off` in lockstep, without and with `--rrd` (one recording of every vehicle,
FLIGHT/fleet.rrd), runs alternated old/new in the same process; prints the median wall time per
flight-second of each, their ratio, the ground station's CPU seconds (the recorders run in its process),
the .rrd size and the recorders' dropped items (must be 0), and the load average around the runs (other
sessions share the machine).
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

sys.path.insert(0, str(Path(__file__).parent))
from bench_fleet_fly import fleet_text


def fly(path: Path, out: Path, rrd: bool) -> tuple[float, dict, float]:
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gcs.cli", "fly", str(path), "--out", str(out), "--perfect-sensing",
                           "--telemetry", "off", *(["--rrd"] if rrd else [])], capture_output=True, text=True,
                          check=False)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"fleet flight failed ({proc.returncode}): {proc.stdout[-800:]} {proc.stderr}")
    fleet = json.loads((out / "fleet.json").read_text())
    flown = max(max(end for _, end in json.loads((out / v["id"] / "summary.json").read_text())["phases_s"].values())
                + 0.5 for v in fleet["vehicles"])
    return wall, fleet, flown


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="2,4,8")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start "
          "(other sessions share it)")
    print("  N  wall/flight-s off  wall/flight-s --rrd  ratio  cpu_gs off[s]  cpu_gs rrd[s]  fleet.rrd[MB]  dropped")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for n in (int(x) for x in args.sizes.split(",")):
            path = root / f"fleet-{n}.yaml"
            path.write_text(fleet_text(n))
            off, on = [], []
            for k in range(args.repeats):  # alternated: the machine's load drifts alike for both
                off.append(fly(path, root / f"off{n}-{k}", False))
                on.append(fly(path, root / f"on{n}-{k}", True))
            per_off = statistics.median(w / f for w, _, f in off)
            per_on = statistics.median(w / f for w, _, f in on)
            cpu_off = statistics.median(d["timing"]["cpu_ground_station_s"] for _, d, _ in off)
            cpu_on = statistics.median(d["timing"]["cpu_ground_station_s"] for _, d, _ in on)
            mb = (root / f"on{n}-{args.repeats - 1}" / "fleet.rrd").stat().st_size / 1e6
            dropped = sum(st["dropped"] for _, d, _ in on for st in d["telemetry"]["dashboards"].values())
            print(f"{n:>3} {per_off:>18.3f} {per_on:>20.3f} {per_on / per_off:>6.2f} {cpu_off:>14.2f} "
                  f"{cpu_on:>14.2f} {mb:>14.1f} {dropped:>8}")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
