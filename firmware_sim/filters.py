"""The firmware's 2-pole Butterworth low-pass (src/utils/src/filter.c, lpf2pInit / lpf2pApply)."""

from __future__ import annotations

import math


class Lpf2p:
    """Direct-form II biquad; cutoff_hz at sample_hz. Mutable, plain floats."""

    __slots__ = ("a1", "a2", "b0", "b1", "b2", "d1", "d2")

    def __init__(self, sample_hz: float, cutoff_hz: float) -> None:
        if not 0.0 < cutoff_hz < 0.5 * sample_hz:
            raise ValueError(f"cutoff {cutoff_hz!r} Hz must be in (0, {0.5 * sample_hz}) Hz")
        ohm = math.tan(math.pi * cutoff_hz / sample_hz)
        k = 2.0 * math.cos(math.pi / 4.0) * ohm
        c = 1.0 + k + ohm * ohm
        self.b0 = ohm * ohm / c
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (ohm * ohm - 1.0) / c
        self.a2 = (1.0 - k + ohm * ohm) / c
        self.d1 = self.d2 = 0.0

    def reset(self, value: float) -> None:
        """Settle the filter at a constant input value."""
        self.d1 = self.d2 = value / (self.b0 + self.b1 + self.b2)

    def apply(self, x: float) -> float:
        """Filter one sample."""
        d0 = x - self.d1 * self.a1 - self.d2 * self.a2
        y = d0 * self.b0 + self.d1 * self.b1 + self.d2 * self.b2
        self.d2 = self.d1
        self.d1 = d0
        return y
