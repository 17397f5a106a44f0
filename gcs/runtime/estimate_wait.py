"""When is the vehicle's position estimate converged enough to fly? Decided on the estimate stream alone.

The onboard EKF starts with a large position uncertainty (Crazyflie firmware: 100 m std in x, y, bounded
to 10 m), so its first Loco ranges make the estimate of a vehicle held still jump by tens of centimetres
within milliseconds, then settle over about a second. A flight started in that transient carries the
jump into every plot and figure. So before the flight timeline starts, the ground station sends
zero-thrust setpoints and watches LOCAL_POSITION_NED; the estimate counts as converged when, over the
last ``window_s`` of samples,

- every axis' standard deviation is at most ``std_m`` (the estimate is not jumping), and
- the means of the window's two halves differ by at most ``drift_m`` on every axis (it is not sliding).

The ground station never sees the truth: this is what the vehicle reports. A timer only limits the wait
(``max_s``); not converged by then is a preflight failure that names the spread and drift it saw.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ConvergenceRule:
    """Thresholds of the test above."""

    window_s: float = 0.5  # s: samples judged together
    std_m: float = 0.05  # m: largest per-axis standard deviation in the window
    drift_m: float = 0.03  # m: largest per-axis change between the window's half means
    max_s: float = 10.0  # s: give up (preflight failure) after this long

    def __post_init__(self) -> None:
        if not (self.window_s > 0 and self.std_m > 0 and self.drift_m > 0 and self.max_s >= 0):
            raise ValueError(f"convergence rule {self!r} needs positive window, std and drift, and max_s >= 0")


class EstimateConvergence:
    """Feed position estimates at rate_hz; ``converged`` once the rule holds over a full window."""

    def __init__(self, rule: ConvergenceRule, rate_hz: float) -> None:
        self.rule = rule
        self.n = max(4, round(rule.window_s * rate_hz))
        self.window: deque[Vec3] = deque(maxlen=self.n)
        self.std_m = math.inf  # m: of the last full window
        self.drift_m = math.inf  # m: of the last full window

    def push(self, p_W: Vec3) -> bool:
        """Add one estimate; True if the estimate has converged."""
        self.window.append(p_W)
        if len(self.window) < self.n:
            return False
        w = list(self.window)
        half = self.n // 2
        std = drift = 0.0
        for q in range(3):
            xs = [p[q] for p in w]
            mean = sum(xs) / len(xs)
            std = max(std, math.sqrt(sum((x - mean) ** 2 for x in xs) / len(xs)))
            a, b = xs[:half], xs[half:]
            drift = max(drift, abs(sum(a) / len(a) - sum(b) / len(b)))
        self.std_m, self.drift_m = std, drift
        return std <= self.rule.std_m and drift <= self.rule.drift_m

    def describe(self) -> str:
        """What the last window showed, for events and errors."""
        if not math.isfinite(self.std_m):
            return f"fewer than {self.n} position samples"
        r = self.rule
        return f"spread {self.std_m:.3f} m (<= {r.std_m:g}), drift {self.drift_m:.3f} m (<= {r.drift_m:g})"
