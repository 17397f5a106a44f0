"""A smooth stand-in for gcs.planning's Plan: quintic rest-to-rest segments through waypoints.

Same interface as the planner's plan (t0_s, tf_s, sample(t) -> RefSample). Used by the tests and by
tests/benchmarks/bench_tracker.py when the paper plan is not wanted (or not available).
"""

from __future__ import annotations

import bisect
import math

from gcs.types import RefSample

PAPER_WAYPOINTS = ((0.0, 0.0, 0.0), (0.5, 2.0, 1.0), (1.5, 2.0, 1.0), (2.0, 0.0, 0.0))
PAPER_TIMES_S = (0.0, 5.0, 10.0, 15.0)


class QuinticWaypointPlan:
    """Piecewise quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 between waypoints (rest at each)."""

    def __init__(
        self,
        waypoints: tuple[tuple[float, float, float], ...] = PAPER_WAYPOINTS,
        times_s: tuple[float, ...] = PAPER_TIMES_S,
    ) -> None:
        self.waypoints = waypoints
        self.times_s = times_s
        self.t0_s = times_s[0]
        self.tf_s = times_s[-1]

    def max_abs_acc(self) -> tuple[float, float, float]:
        """Peak |q_ddot| per axis: 10 / sqrt(3) * |D| / T^2 for a quintic rest-to-rest segment."""
        c = 10.0 / math.sqrt(3.0)
        out = [0.0, 0.0, 0.0]
        for i in range(len(self.times_s) - 1):
            dt = self.times_s[i + 1] - self.times_s[i]
            for q in range(3):
                dq = abs(self.waypoints[i + 1][q] - self.waypoints[i][q])
                out[q] = max(out[q], c * dq / (dt * dt))
        return (out[0], out[1], out[2])

    def sample(self, t: float) -> RefSample:
        ts = self.times_s
        t = min(max(t, ts[0]), ts[-1])
        i = min(max(bisect.bisect_right(ts, t) - 1, 0), len(ts) - 2)
        dt = ts[i + 1] - ts[i]
        tau = (t - ts[i]) / dt
        s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / dt
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (dt * dt)
        a, b = self.waypoints[i], self.waypoints[i + 1]
        p = tuple(a[q] + (b[q] - a[q]) * s for q in range(3))
        v = tuple((b[q] - a[q]) * ds for q in range(3))
        acc = tuple((b[q] - a[q]) * dds for q in range(3))
        return RefSample(p_W=p, v_W=v, a_W=acc)
