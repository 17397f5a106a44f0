"""Tracker figures for the closing note (run by hand, not collected by pytest):

    .venv/bin/python tests/benchmarks/bench_tracker.py [--steps 100000] [--seed 7]

1. Step cost of the tracker: reference evaluation (FlightReference over the planned paper mission)
   + law (40)-(42) + (35) + thrust16 conversion, median over N individually timed steps (timer
   overhead measured in the same process and subtracted), and the law alone for comparison.
2. IAE (section 5.3, integral over [0, 20] s of ||xi_ref - xi||) of the ideal-model closed loop on the
   paper mission: perfect attitude, and first-order attitude lags of 30 ms and 100 ms.
3. Worst |roll_r|, |pitch_r|, T_r over a random sweep of huge errors, any yaw, references inside U.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gcs.control.ideal_model import simulate_closed_loop  # noqa: E402
from gcs.control.reference import FlightReference  # noqa: E402
from gcs.control.tracker import Tracker  # noqa: E402
from gcs.mission import load_mission  # noqa: E402
from gcs.planning import plan_mission  # noqa: E402
from gcs.types import RefSample, VehicleState  # noqa: E402
from protocols.thrust import ThrustCurve  # noqa: E402


def timer_overhead_ns(n: int) -> float:
    clock = time.perf_counter_ns
    samples = []
    for _ in range(n):
        t0 = clock()
        samples.append(clock() - t0)
    return statistics.median(samples)


def bench_step(tracker: Tracker, ref: FlightReference, states: list[VehicleState], n: int) -> tuple[float, float]:
    """Median ns per step: (reference + law + thrust16, law + thrust16 only)."""
    clock = time.perf_counter_ns
    sample, command = ref.sample, tracker.command
    m = len(states)
    times = [(i % 2000) * 0.01 for i in range(n)]
    full = []
    for i in range(n):
        s = states[i % m]
        t = times[i]
        t0 = clock()
        command(sample(t), s)
        full.append(clock() - t0)
    refs = [sample(t) for t in times[:m]]
    law = []
    for i in range(n):
        r, s = refs[i % m], states[i % m]
        t0 = clock()
        command(r, s)
        law.append(clock() - t0)
    return statistics.median(full), statistics.median(law)


def sweep_bounds(tracker: Tracker, n: int, rng: np.random.Generator) -> tuple[float, float, float, float]:
    d = tracker.design
    U = np.asarray(d.U)
    e = rng.standard_normal((n, 3)) * 10.0 ** rng.uniform(-3.0, 6.0, (n, 1))
    ed = rng.standard_normal((n, 3)) * 10.0 ** rng.uniform(-3.0, 6.0, (n, 1))
    a = rng.uniform(-1.0, 1.0, (n, 3)) * U * (1.0 - 1e-12)
    yaw = rng.uniform(-math.pi, math.pi, n)
    roll = pitch = t_max = 0.0
    u_z_min = math.inf
    for i in range(n):
        ref = RefSample(tuple(e[i]), tuple(ed[i]), tuple(a[i]))
        cmd = tracker.command(ref, VehicleState(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, float(yaw[i])))
        assert cmd.fault is None
        roll, pitch = max(roll, abs(cmd.roll_r)), max(pitch, abs(cmd.pitch_r))
        t_max, u_z_min = max(t_max, cmd.thrust_m_s2), min(u_z_min, cmd.u[2])
    return roll, pitch, t_max, u_z_min


def main(steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    res = plan_mission(load_mission(ROOT / "missions" / "paper.yaml"))
    tracker = Tracker(res.design, ThrustCurve(res.mission.vehicle.mass_kg))
    ref = FlightReference(res.plan, res.mission.hover_s)
    print(f"paper mission: plan ok={res.ok}, design U = {tuple(round(u, 4) for u in res.design.U)}, "
          f"eps_c = {math.degrees(res.design.eps_c):.2f} deg, hover {res.mission.hover_s} s")

    runs = {}
    for name, tau in (("ideal (perfect attitude)", 0.0), ("attitude lag 30 ms", 0.030), ("attitude lag 100 ms", 0.100)):
        t0 = time.perf_counter()
        r = simulate_closed_loop(tracker, ref, tau_s=tau)
        runs[name] = r
        print(f"IAE [0, 20] s, {name:26s}: {r.iae:.5f} m s   max ||e|| = {r.error_norm.max() * 100:.3f} cm, "
              f"max |roll_r| = {math.degrees(np.abs(r.roll_r).max()):.3f} deg, "
              f"max |pitch_r| = {math.degrees(np.abs(r.pitch_r).max()):.3f} deg, "
              f"T_r in [{r.thrust_r_m_s2.min():.3f}, {r.thrust_r_m_s2.max():.3f}] m/s^2 "
              f"(sim {time.perf_counter() - t0:.2f} s)")

    states = [
        VehicleState(float(t), tuple(map(float, p)), tuple(map(float, v)), float(a[0]), float(a[1]), float(a[2]))
        for t, p, v, a in zip(
            runs["attitude lag 30 ms"].t_s[::10], runs["attitude lag 30 ms"].p_W[::10],
            runs["attitude lag 30 ms"].v_W[::10], runs["attitude lag 30 ms"].attitude[::10], strict=True,
        )
    ]
    over = timer_overhead_ns(steps)
    full_ns, law_ns = bench_step(tracker, ref, states, steps)
    print(f"tracker step (reference + law + thrust16), median over {steps} steps: "
          f"{(full_ns - over) / 1000:.2f} us  (raw {full_ns / 1000:.2f} us, timer overhead {over / 1000:.3f} us)")
    print(f"tracker law + thrust16 only (reference precomputed), median over {steps} steps: "
          f"{(law_ns - over) / 1000:.2f} us")

    n_sweep = min(steps, 100_000)
    roll, pitch, t_max, u_z_min = sweep_bounds(tracker, n_sweep, rng)
    d = tracker.design
    print(f"bounds sweep ({n_sweep} random huge errors, any yaw, a_ref inside U): worst |roll_r| = "
          f"{math.degrees(roll):.6f} deg, |pitch_r| = {math.degrees(pitch):.6f} deg (eps_c "
          f"{math.degrees(d.eps_c):.2f}), max T_r = {t_max:.4f} (T_limit {d.thrust_limit_m_s2}), "
          f"min u_z = {u_z_min:.4f} (> -g = {-d.g})")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()
    main(a.steps, a.seed)
