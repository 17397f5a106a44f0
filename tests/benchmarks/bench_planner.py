"""Planning-time figures for missions/paper.yaml (run by hand: python tests/benchmarks/bench_planner.py).

Prints: the median of 20 plans in a warm process (program built once), one cold CLI run, and the
certified/sampled cost ratio with the sampled mode's worst violation between samples.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from dataclasses import replace

from gcs.mission import load_mission
from gcs.planning import Planner, plan_mission

PAPER_SECONDS_YALMIP = 7.81  # the paper, section 5.1


def main() -> None:
    mission = load_mission("missions/paper.yaml")
    planner = Planner()
    first = plan_mission(mission, planner)
    times, solves = [], []
    for _ in range(20):
        t = time.perf_counter()
        r = plan_mission(mission, planner)
        times.append(time.perf_counter() - t)
        solves.append(r.report.solve_time_s)
    med = statistics.median(times)
    print(f"first plan (build + solve + check): {first.report.plan_time_s * 1e3:.1f} ms "
          f"(build {first.report.build_time_s * 1e3:.1f} ms)")
    print(f"warm plan_mission, median of 20: {med * 1e3:.2f} ms "
          f"(IPOPT solve median {statistics.median(solves) * 1e3:.2f} ms); "
          f"ratio to the paper's {PAPER_SECONDS_YALMIP} s: {PAPER_SECONDS_YALMIP / med:.0f}x faster")
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gcs.cli", "plan", "missions/paper.yaml"], check=True, capture_output=True)
    print(f"cold CLI run `gcs plan missions/paper.yaml`: {time.perf_counter() - t:.3f} s (imports included)")
    sampled = plan_mission(replace(mission, spline=replace(mission.spline, constraint_mode="sampled")), planner)
    print(f"cost certified {first.report.cost:.6f} / sampled {sampled.report.cost:.6f} = "
          f"{first.report.cost / sampled.report.cost:.5f} (20 control points, degree 5)")
    print(f"sampled mode ({mission.spline.n_samples} samples): max eps between samples "
          f"{sampled.report.dense.max_eps_deg:.4f} deg vs eps_d {5:g} deg "
          f"(violation {sampled.report.dense.max_eps_deg - 5:.4f} deg); "
          f"certified max eps {first.report.dense.max_eps_deg:.4f} deg")


if __name__ == "__main__":
    main()
