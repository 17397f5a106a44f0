"""The blueprint a recording carries, read back from the .rrd: one place per view, named tabs, the
Overview's plots, angle ranges that keep the bound lines inside the plot, and data behind every view."""

from __future__ import annotations

import math

import pytest
from blueprint_read import check_layout, read_blueprint, temporal_rows, views_without_data

from gcs.dashboard.blueprint import AXIS_MARGIN, THRUST_SPAN_DG, axis_ranges


def test_every_view_sits_in_one_named_tab_and_overview_has_every_axis(live_rrd):
    bp = read_blueprint(live_rrd)
    tabs = check_layout(bp)  # a view shared by two containers shows blank in one of them
    assert list(tabs) == ["Overview", "Angles (fig. 5, 8-9)", "Position (fig. 7)", "Thrust (fig. 10)", "u_q",
                          "Error, IAE, jitter", "Link, events"]
    origins = {v.name: v.origin for v in bp.views.values()}
    overview = [origins[n] for n in tabs["Overview"]]
    assert overview == ["/plots/cf1/position/x", "/plots/cf1/position/y", "/plots/cf1/position/z",
                        "/plots/cf1/attitude", "/plots/cf1/thrust", "/plots/cf1/error"]
    assert [origins[n] for n in tabs["Angles (fig. 5, 8-9)"]] == ["/plots/cf1/reference_angles",
                                                                  "/plots/cf1/attitude"]
    link = [origins[n] for n in tabs["Link, events"]]
    assert link == ["/plots/cf1/link/frames", "/plots/cf1/link/faults", "/plots/cf1/link/rtt",
                    "/plots/cf1/link/clock_offset", "/plots/cf1/link/signing", "/events/cf1"]
    assert all(n.endswith("[deg]") for n in tabs["Angles (fig. 5, 8-9)"])


def test_angle_plots_are_in_degrees_with_the_bounds_inside(live_rrd, flight):
    bp = read_blueprint(live_rrd)
    ranges = {v.origin: v.y_range for v in bp.views.values() if v.y_range is not None}
    eps_c_deg, eps_d_deg = math.degrees(flight.flight.eps_c), math.degrees(flight.flight.eps_d)
    assert eps_c_deg == pytest.approx(8.0)
    assert ranges["/plots/cf1/attitude"] == pytest.approx((-AXIS_MARGIN * eps_c_deg, AXIS_MARGIN * eps_c_deg))
    assert ranges["/plots/cf1/reference_angles"] == pytest.approx((-AXIS_MARGIN * eps_d_deg,
                                                                   AXIS_MARGIN * eps_d_deg))
    # the +-eps_c lines and every roll_r, pitch_r of the flight are strictly inside the plotted range
    worst = max(max(abs(s.roll_r), abs(s.pitch_r)) for s in flight.ticks)
    assert math.degrees(worst) <= eps_c_deg < ranges["/plots/cf1/attitude"][1]
    assert axis_ranges(None) == {}
    # figure 10: g +- 3 delta_g holds every T_r and T_ref of the flight; T_limit is named, not plotted
    f = flight.flight
    lo, hi = ranges["/plots/cf1/thrust"]
    assert (lo, hi) == pytest.approx((f.g - THRUST_SPAN_DG * f.delta_g_m_s2, f.g + THRUST_SPAN_DG * f.delta_g_m_s2))
    assert lo < min(s.thrust_m_s2 for s in flight.ticks) <= max(s.thrust_m_s2 for s in flight.ticks) < hi < 20.18
    assert all("T_limit 20.18 above the axis" in v.name for v in bp.views.values() if v.origin.endswith("/thrust"))


def test_every_view_of_the_live_recording_has_rows(live_rrd):
    assert views_without_data(live_rrd) == []
    rows = temporal_rows(live_rrd)
    assert rows["/plots/cf1/link/clock_offset"] == rows["/plots/cf1/link/rtt"] == 20


def test_a_view_without_data_is_reported(live_rrd, flight, rerun_home, tmp_path):
    """The check can fail: a recording with ticks but no link samples leaves the link views empty."""
    from gcs.dashboard.flight_dir import RecordedFlight, feed
    from gcs.dashboard.recorder import RerunDashboard
    from gcs.dashboard.target import SaveRrd

    path = tmp_path / "no-links.rrd"
    board = RerunDashboard(SaveRrd(path), "cf1", blocking=True)
    board.publish_flight(flight.flight)  # after construction, as gcs fly does: the blueprint follows it
    feed(RecordedFlight(flight.ticks[:300], flight.events[:1], [], flight.flight), board)
    empty = views_without_data(path)
    assert len(empty) == 5
    assert all("/plots/cf1/link/" in e for e in empty)
    ranges = {v.origin: v.y_range for v in read_blueprint(path).views.values() if v.y_range is not None}
    assert ranges["/plots/cf1/attitude"] == pytest.approx((-10.4, 10.4))
