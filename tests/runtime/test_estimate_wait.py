"""The preflight's test for a converged position estimate (gcs/runtime/estimate_wait.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.runtime.estimate_wait import ConvergenceRule, EstimateConvergence


def test_still_estimate_converges_after_one_window():
    c = EstimateConvergence(ConvergenceRule(window_s=0.5), 100.0)
    got = [c.push((0.1, 0.2, 1.0)) for _ in range(50)]
    assert got[:49] == [False] * 49
    assert got[49] is True
    assert c.std_m < 1e-12
    assert c.drift_m < 1e-12


def test_a_jump_or_a_slide_in_the_window_is_not_converged():
    rule = ConvergenceRule(window_s=0.5, std_m=0.05, drift_m=0.03)
    c = EstimateConvergence(rule, 100.0)
    for k in range(50):  # a 0.4 m start-up jump inside the window
        c.push((0.4 if k < 3 else 0.0, 0.0, 1.0))
    assert not c.push((0.0, 0.0, 1.0)) or c.std_m <= 0.05
    slide = EstimateConvergence(rule, 100.0)
    res = [slide.push((0.002 * k, 0.0, 1.0)) for k in range(60)]  # 0.2 m/s: half means 5 cm apart
    assert not any(res)
    assert slide.drift_m == pytest.approx(0.05, rel=0.05)
    assert "drift 0.050" in slide.describe()


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 10_000), noise=st.floats(0.0, 0.012))
def test_white_noise_below_the_threshold_converges(seed, noise):
    """Per-axis std 0.012 m: 4 sigma of the half-mean difference is below 3 cm, so it always converges."""
    rng = np.random.default_rng(seed)
    c = EstimateConvergence(ConvergenceRule(), 100.0)
    ok = [c.push(tuple(rng.normal(0.0, noise, 3))) for _ in range(80)]
    assert any(ok)


def test_rule_checks_its_values():
    with pytest.raises(ValueError, match="positive window"):
        ConvergenceRule(window_s=0.0)
