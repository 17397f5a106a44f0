"""Random-mission benchmark of the certified planner (run by hand: python tests/benchmarks/bench_planner_random.py).

Plans N missions of tests/planning/random_missions.py (fixed seed) with plan_mission and counts:
verified (dense check clean, design done) / proven infeasible (a checked certificate) / rejected without
proof (any other refusal: no certificate, dense-check failure, design refusal, mission error) / crashed.
Prints the p50 and p99 of Clarabel's solve call and of the whole plan_mission. Then a second method on a
sample: IPOPT on the same certified constraint set (the old path, Planner(certified_solver="ipopt")) must
find no feasible point for each sampled certificate, and the same cost for each sampled verified plan.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root, for tests.planning

from gcs.errors import InfeasiblePlanError, MissionError
from gcs.planning import Planner, plan_mission
from gcs.planning.infeasibility import CertifiedInfeasibleError
from tests.planning.random_missions import base_mission, random_mission


def percentile_ms(xs: list[float], q: float) -> float:
    return float(np.percentile(np.array(xs), q)) * 1e3 if xs else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--sample", type=int, default=40, help="missions of each verdict cross-checked by IPOPT")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared with other sessions)")
    base, rng = base_mission(), np.random.default_rng(args.seed)
    counts: collections.Counter[str] = collections.Counter()
    solve_s, plan_s, families, statuses = [], [], collections.Counter(), collections.Counter()
    verified, proven, examples = [], [], {}
    t_all = time.perf_counter()
    for i in range(args.n):
        mission = random_mission(base, rng, i)
        t = time.perf_counter()
        try:
            result = plan_mission(mission, Planner())
            kind = "verified" if result.ok else "rejected without proof (dense check)"
            solve_s.append(result.report.solve_time_s)
            statuses[f"{result.report.solver_status}, backoff {result.report.cone_backoff:g}"] += 1
            if result.ok:
                verified.append((mission, result.report.cost))
        except CertifiedInfeasibleError as exc:
            kind = "proven infeasible"
            solve_s.append(exc.solution.solve_time_s)
            families[exc.verdict.family] += 1
            proven.append(mission)
        except (InfeasiblePlanError, MissionError) as exc:
            kind = "rejected without proof"
            examples.setdefault(kind, str(exc))
        except Exception as exc:  # a benchmark counts crashes instead of stopping
            kind = "crashed"
            examples.setdefault(kind, repr(exc))
        plan_s.append(time.perf_counter() - t)
        counts[kind] += 1
    total = time.perf_counter() - t_all
    print(f"{args.n} random missions, seed {args.seed}, {total:.1f} s in all")
    for kind in ("verified", "proven infeasible", "rejected without proof", "rejected without proof (dense check)",
                 "crashed"):
        print(f"  {kind:40s} {counts[kind]:5d}")
    print(f"  certificates by leading family: {dict(families)}")
    print(f"  solved plans by final status and cone backoff: {dict(statuses)}")
    for kind, text in examples.items():
        print(f"  first {kind}: {text[:300]}")
    print(f"Clarabel solve call: p50 {percentile_ms(solve_s, 50):.2f} ms, p99 {percentile_ms(solve_s, 99):.2f} ms "
          f"({len(solve_s)} solves)")
    print(f"whole plan_mission (build + solve + check + design, or the verdict's bisection): "
          f"p50 {percentile_ms(plan_s, 50):.1f} ms, p99 {percentile_ms(plan_s, 99):.1f} ms")

    sample_rng = np.random.default_rng(args.seed + 1)
    agree = disagree = 0
    for m in sample_rng.permutation(len(proven))[: args.sample]:
        try:
            Planner(certified_solver="ipopt").plan(proven[int(m)])
            disagree += 1
        except InfeasiblePlanError:
            agree += 1
    print(f"second method, IPOPT on the same constraint set: {agree} of {agree + disagree} sampled certificates "
          f"confirmed (IPOPT found no feasible point), {disagree} contradicted")
    worst = 0.0
    n_ok = 0
    for m in sample_rng.permutation(len(verified))[: args.sample]:
        mission, cost = verified[int(m)]
        try:
            old = Planner(certified_solver="ipopt").plan(mission)[1]
        except InfeasiblePlanError:
            print(f"  IPOPT failed on a mission Clarabel verified: {mission.name}")
            continue
        n_ok += 1
        worst = max(worst, abs(old.cost - cost) / cost)
    print(f"sampled verified plans: IPOPT's cost equals Clarabel's within {worst:.1e} (relative, {n_ok} missions)")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
