"""Planning-time figures for missions/paper.yaml (run by hand: python tests/benchmarks/bench_planner.py).

Old (CasADi/IPOPT, the certified program as a nonlinear program) and new (Clarabel, the same program as a
cone program) side by side in one process: first plan (program build + solve + check), warm plan_mission
(solve + dense check + bound design; wall and process CPU time, which a loaded machine inflates less)
and solve alone, medians of 20; then cold processes (imports included):
the real `gcs plan` CLI and the same plan through the old path; the certified/sampled cost ratio.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace

from gcs.mission import load_mission
from gcs.planning import Planner, plan_mission

PAPER_SECONDS_YALMIP = 7.81  # the paper, section 5.1
N = 20
OLD_COLD = (
    "from gcs.mission import load_mission; from gcs.planning import Planner, plan_mission; "
    "plan_mission(load_mission('missions/paper.yaml'), Planner(certified_solver='ipopt'))"
)


def warm(solver: str) -> dict[str, float]:
    mission = load_mission("missions/paper.yaml")
    planner = Planner(certified_solver=solver)
    t = time.perf_counter()
    first = plan_mission(mission, planner)
    first_s = time.perf_counter() - t
    times, cpus, solves = [], [], []
    for _ in range(N):
        t, c = time.perf_counter(), time.process_time()
        r = plan_mission(mission, planner)
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        solves.append(r.report.solve_time_s)
    return {
        "first_ms": first_s * 1e3,
        "build_ms": first.report.build_time_s * 1e3,
        "warm_ms": statistics.median(times) * 1e3,
        "warm_cpu_ms": statistics.median(cpus) * 1e3,
        "solve_ms": statistics.median(solves) * 1e3,
        "cost": r.report.cost,
        "max_eps_deg": r.report.dense.max_eps_deg,
    }


def cold(args: list[str], runs: int = 3) -> float:
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, capture_output=True)
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main() -> None:
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared with other sessions)")
    # new first: after IPOPT has run, its worker threads keep spinning and double the process CPU time of
    # whatever runs next in the process (measured: 4.1 -> 7.1 ms CPU for the same warm Clarabel plan)
    new = warm("clarabel")
    old = warm("ipopt")
    print(f"{'paper mission':38s} {'old (IPOPT)':>12s} {'new (Clarabel)':>15s} {'old/new':>8s}")
    for key, label in (
        ("first_ms", "first plan in the process [ms]"),
        ("build_ms", "  of which program build [ms]"),
        ("warm_ms", f"warm plan_mission, median of {N} [ms]"),
        ("warm_cpu_ms", "  the same in process CPU time [ms]"),
        ("solve_ms", f"solve alone, median of {N} [ms]"),
    ):
        print(f"{label:38s} {old[key]:12.2f} {new[key]:15.2f} {old[key] / new[key]:8.1f}")
    print(f"cost (32): old {old['cost']:.12f}, new {new['cost']:.12f}, relative difference "
          f"{abs(old['cost'] - new['cost']) / new['cost']:.1e}; max eps {old['max_eps_deg']:.4f} / "
          f"{new['max_eps_deg']:.4f} deg")
    ratio = PAPER_SECONDS_YALMIP / new["warm_ms"] * 1e3
    print(f"warm plan_mission vs the paper's {PAPER_SECONDS_YALMIP} s: {ratio:.0f}x")
    print(f"cold process, median of 3: `gcs plan missions/paper.yaml` (new) "
          f"{cold(['-m', 'gcs.cli', 'plan', 'missions/paper.yaml']):.3f} s; "
          f"the same plan through the old path {cold(['-c', OLD_COLD]):.3f} s")
    mission = load_mission("missions/paper.yaml")
    sampled = plan_mission(replace(mission, spline=replace(mission.spline, constraint_mode="sampled")))
    print(f"cost certified {new['cost']:.6f} / sampled {sampled.report.cost:.6f} = "
          f"{new['cost'] / sampled.report.cost:.5f} (20 control points, degree 5)")
    print(f"sampled mode ({mission.spline.n_samples} samples): max eps between samples "
          f"{sampled.report.dense.max_eps_deg:.4f} deg vs eps_d 5 deg; certified max eps {new['max_eps_deg']:.4f} deg")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
