"""`gcs fly` figures (run by hand: python tests/benchmarks/bench_fly.py [--realtime-only]).

- Lockstep wall time of the whole paper flight, emulator start included (median of 5 runs).
- IAE (section 5.3, 20 s window) with perfect sensing, with the default Loco noise (seeds 0-9) and with
  the pessimistic range noise 0.25 m (the firmware EKF's own value; seeds 0-4).
- Real time at 100 Hz: loop jitter median/p99/max and the CPU use of each process.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def fly(out: Path, *args: str) -> tuple[float, dict]:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gcs.cli", "fly", "missions/paper.yaml", "--out", str(out), *args],
                   check=True, capture_output=True)
    return time.perf_counter() - t, json.loads((out / "summary.json").read_text())


def main() -> None:
    realtime_only = "--realtime-only" in sys.argv
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        if not realtime_only:
            walls = []
            for i in range(5):
                w, s = fly(root / f"p{i}", "--perfect-sensing")
                walls.append(w)
            print("lockstep paper flight, wall time incl. emulator start and planning: "
                  f"median {statistics.median(walls):.2f} s"
                  f" (min {min(walls):.2f}, max {max(walls):.2f}) for {s['phases_s']['land'][1]:.1f} s of flight")
            print(f"IAE perfect sensing: {s['iae']:.4f} (truth {s['iae_truth']:.4f})")
            for label, seeds, extra in (("default Loco noise (0.15 m per range)", range(10), ()),
                                        ("range noise 0.25 m", range(5), ("--range-noise-std", "0.25"))):
                iae, iae_t = [], []
                for seed in seeds:
                    _, s = fly(root / f"l{seed}{len(extra)}", "--seed", str(seed), "--telemetry", "off", *extra)
                    iae.append(s["iae"])
                    iae_t.append(s["iae_truth"])
                print(f"IAE {label}, seeds {seeds[0]}-{seeds[-1]}: truth median {statistics.median(iae_t):.4f} "
                      f"[{min(iae_t):.4f}, {max(iae_t):.4f}]; estimate median {statistics.median(iae):.4f} "
                      f"[{min(iae):.4f}, {max(iae):.4f}]")
        w, s = fly(root / "rt", "--realtime", "--perfect-sensing")
        j, cpu = s["loop"]["jitter_ms"], s["timing"]
        print(f"real time 100 Hz: jitter median {j['median']:.3f} ms, p99 {j['p99']:.3f} ms, max {j['max']:.3f} ms, "
              f"overruns {s['loop']['overruns']}; wall {w:.1f} s")
        gs = cpu["cpu_ground_station_s"]
        print(f"CPU: ground station {gs:.2f} s ({100 * gs / w:.0f}%), "
              f"emulator {cpu['cpu_emulator_s']:.2f} s ({100 * cpu['cpu_emulator_s'] / w:.0f}%) over {w:.1f} s")


if __name__ == "__main__":
    main()
