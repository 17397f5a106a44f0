"""TIMESYNC: the pure estimator, and a round trip against the real emulator."""

from __future__ import annotations

import math
import time

import pytest

from gcs.link.mavlink_link import TimesyncEstimator, open_link
from gcs.link.sitl import SitlOptions
from protocols.setpoint import encode_attitude_target


def test_estimator_recovers_offset_and_rtt_of_a_symmetric_path():
    est = TimesyncEstimator()
    remote_minus_local = 5.25
    for k in range(10):
        t0 = 100.0 + k
        ts1 = est.request(t0)
        tc1 = round((t0 + 0.01 + remote_minus_local) * 1e9)  # remote stamps at the middle
        sample = est.reply(tc1, ts1, t0 + 0.02)
        assert sample is not None
    assert est.rtt_s == pytest.approx(0.02, abs=1e-9)
    assert est.offset_s == pytest.approx(remote_minus_local, abs=1e-6)
    assert est.samples == 10
    assert est.report()["replies"] == 10


def test_estimator_median_ignores_one_slow_round_trip_and_stale_answers():
    est = TimesyncEstimator()
    for k, rtt in enumerate([0.010, 0.011, 0.5, 0.012, 0.010]):
        t0 = float(k)
        ts1 = est.request(t0)
        est.reply(round((t0 + rtt / 2) * 1e9), ts1, t0 + rtt)
    assert est.rtt_s == pytest.approx(0.011)
    assert est.reply(123, 999, 10.0) is None  # not one of our requests
    ts1 = est.request(20.0)
    assert est.reply(1, ts1, 19.0) is None  # answer before the request: clock went back
    assert est.unmatched == 2


def test_estimator_ts1_values_are_unique_and_positive():
    est = TimesyncEstimator()
    values = [est.request(0.0) for _ in range(5)]
    assert values == sorted(set(values))
    assert values[0] >= 1
    assert est.rtt_s is None
    assert est.offset_s is None


def test_timesync_round_trip_against_the_emulator():
    with open_link("sitl", sitl_options=SitlOptions(seed=3)) as link:
        link.wait_heartbeat(5.0)
        for k in range(5):
            link.send_timesync()
            link.send_attitude_target(encode_attitude_target(0.0, 0.0, 0.0, 0.0, 0), 10 * k)
            deadline = time.monotonic() + 2
            while link.timesync.replies <= k and time.monotonic() < deadline:
                link.poll(0.05)
        report = link.timesync.report()
    assert report["replies"] == 5
    assert report["unmatched"] == 0
    rtt = report["rtt_s"]
    assert math.isfinite(rtt)
    assert 0 <= rtt < 1.0
    # lockstep: the vehicle's clock is simulated time since its start (tens of ms), so remote - local
    # is about minus the Unix time now
    assert report["offset_s"] == pytest.approx(-time.time(), abs=60)
