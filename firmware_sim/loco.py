"""Loco Positioning System in two-way ranging (TWR) mode: the tag's view.

The tag polls the anchors round-robin, one exchange every ``range_period_s``. Each range is the true
distance plus Gaussian noise; with probability ``outlier_prob`` it is an outlier with a uniform positive
bias (multipath / non-line-of-sight). Like FW lpsTwrTag.c (crazyflie-firmware 2a18fc29), each anchor keeps
its last 32 ranges and a new range is passed to the EKF only if it is less than 4 sample standard deviations
(N - 1, arm_std_f32) from their mean. The history starts as 32 zeros, so the gate works from the first
range: the first two ranges of each anchor are rejected (mean and spread still near zero), then the gate
is wide open and tightens as the zeros leave the history. Every range enters the history, accepted or not.
The firmware supports up to 8 TWR anchors (deck Kconfig); the default room has 6 (the paper's).

Random numbers come from the injected numpy Generator, drawn in fixed-size blocks so a seed gives the
same sequence whatever the stepping pattern.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np

from firmware_sim.params import LocoParams

_BLOCK = 1024


class Range(NamedTuple):
    """One accepted TWR range."""

    anchor_index: int
    anchor_W: tuple[float, float, float]  # m, world z-up
    distance_m: float  # m, measured


class LocoTag:
    """Round-robin TWR ranging with noise, outliers and the 4-sigma gate."""

    def __init__(self, params: LocoParams, rng: np.random.Generator) -> None:
        if len(params.anchors) < 1:
            raise ValueError("Loco needs at least one anchor")
        self.params = params
        self.rng = rng
        self.anchors = tuple(tuple(float(c) for c in a) for a in params.anchors)
        self.next_anchor = 0
        self.history: list[deque] = [  # FW: a static array, zeros at boot
            deque([0.0] * params.gate_history, maxlen=params.gate_history) for _ in self.anchors
        ]
        self._sum = [0.0] * len(self.anchors)  # running sum and sum of squares of each history
        self._sumsq = [0.0] * len(self.anchors)
        self._appends = [0] * len(self.anchors)
        self.measured = 0  # ranges measured
        self.outliers_injected = 0  # ranges that got an outlier bias
        self.rejected = 0  # ranges the gate rejected
        self._i = _BLOCK
        self._noise = self._u = self._bias = None

    def set_noise(self, range_noise_std_m: float, outlier_prob: float) -> None:
        """Change the noise levels (MAVLink PARAM_SET)."""
        from dataclasses import replace

        self.params = replace(self.params, range_noise_std_m=range_noise_std_m, outlier_prob=outlier_prob)

    def _refill(self) -> None:
        p = self.params
        self._noise = self.rng.standard_normal(_BLOCK).tolist()
        self._u = self.rng.random(_BLOCK).tolist()
        self._bias = self.rng.uniform(p.outlier_min_m, p.outlier_max_m, _BLOCK).tolist()
        self._i = 0

    def measure(self, px: float, py: float, pz: float) -> Range | None:
        """One exchange with the next anchor from true position (px, py, pz); None if gated."""
        if self._i >= _BLOCK:
            self._refill()
        i = self._i
        self._i = i + 1
        k = self.next_anchor
        self.next_anchor = (k + 1) % len(self.anchors)
        ax, ay, az = self.anchors[k]
        p = self.params
        d = math.sqrt((px - ax) ** 2 + (py - ay) ** 2 + (pz - az) ** 2) + p.range_noise_std_m * self._noise[i]
        if self._u[i] < p.outlier_prob:
            d += self._bias[i]
            self.outliers_injected += 1
        self.measured += 1
        hist = self.history[k]
        n = hist.maxlen
        mean = self._sum[k] / n
        var = max(0.0, (self._sumsq[k] - n * mean * mean) / (n - 1))
        accept = abs(d - mean) < p.gate_sigmas * math.sqrt(var)
        if not accept:
            self.rejected += 1
        old = hist[0]
        self._sum[k] -= old
        self._sumsq[k] -= old * old
        hist.append(d)
        self._sum[k] += d
        self._sumsq[k] += d * d
        self._appends[k] += 1
        if self._appends[k] % 1024 == 0:  # re-sum now and then so rounding cannot build up
            self._sum[k] = math.fsum(hist)
            self._sumsq[k] = math.fsum(h * h for h in hist)
        return Range(k, self.anchors[k], d) if accept else None
