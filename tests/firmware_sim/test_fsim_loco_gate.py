"""The Loco outlier gate as lpsTwrTag.c has it (crazyflie-firmware 2a18fc29): a history of 32 zeros at boot,
sample standard deviation (N - 1), strict 4-sigma test, every range into the history; up to 8 anchors."""

from __future__ import annotations

import math
from statistics import mean, stdev

import numpy as np
from fsim_helpers import fly, make_vehicle
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from firmware_sim.loco import LocoTag
from firmware_sim.params import LocoParams
from protocols.setpoint import FirmwareSetpoint


def _tag(**kw) -> LocoTag:
    return LocoTag(LocoParams(**{"outlier_prob": 0.0, **kw}), np.random.default_rng(0))


def test_the_first_two_ranges_of_each_anchor_are_rejected_then_the_gate_opens():
    tag = _tag()
    got = [tag.measure(0.0, 0.0, 1.0) for _ in range(6 * 5)]
    for k in range(6):
        per_anchor = got[k::6]
        assert per_anchor[0] is None
        assert per_anchor[1] is None
        assert all(r is not None for r in per_anchor[2:])
    assert tag.rejected == 12


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 1000), probe=st.floats(-3.0, 3.0))
def test_gate_is_the_sample_std_of_the_history(seed, probe):
    tag = _tag(range_noise_std_m=0.2)
    for _ in range(6 * 40):  # fill every history with real ranges
        tag.measure(0.5, 0.5, 1.0)
    k = tag.next_anchor
    hist = list(tag.history[k])
    m, s = mean(hist), stdev(hist)  # stdev: N - 1
    d_true = math.dist((0.5, 0.5, 1.0), tag.anchors[k])
    # put the next range at mean + probe * 4 s exactly, by choosing the position along the anchor's ray
    target = m + probe * 4.0 * s
    assume(target > 0.05)
    scale = target / d_true
    ax, ay, az = tag.anchors[k]
    p = (ax + (0.5 - ax) * scale, ay + (0.5 - ay) * scale, az + (1.0 - az) * scale)
    if tag._i >= len(tag._noise):
        tag._refill()
    tag._noise[tag._i] = 0.0
    r = tag.measure(*p)
    if abs(probe) < 0.999:
        assert r is not None
    elif abs(probe) > 1.001:
        assert r is None


def test_eight_anchors_range_and_the_ekf_uses_them():
    anchors = ((-2, -2, 0.1), (2, -2, 0.1), (2, 2, 0.1), (-2, 2, 0.1),
               (-2, -2, 2.9), (2, -2, 2.9), (2, 2, 2.9), (-2, 2, 2.9))
    v = make_vehicle(1, sensing="loco", loco=LocoParams(anchors=anchors), start="airborne",
                     start_position_m=(0.2, 0.1, 1.0))
    fly(v, FirmwareSetpoint(0.0, 0.0, 0.0, 0), 3.0)
    assert len(v.loco.history) == 8
    assert v.loco.measured == 600
    assert math.dist(v.estimate.p_W, v.truth.p_W) < 0.2
