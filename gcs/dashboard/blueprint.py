"""The default Rerun blueprint: the 3D scene on the left, the paper's figures as tabs of plots on the right."""

from __future__ import annotations

from typing import Any

from gcs.dashboard.series import SERIES, TIMELINE, plots_root


def default_blueprint(vehicle_id: str) -> Any:
    """3D view (room, anchors, waypoints, plan, flown path, pose) + time series tabs + event log."""
    import rerun.blueprint as rrb

    p = plots_root(vehicle_id)
    view = {s.path: rrb.TimeSeriesView(origin=f"/{p}/{s.path}", name=s.title) for s in SERIES}
    whole_flight = rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    scene = rrb.Spatial3DView(origin="/world", name="3D: room, anchors, plan, flown path", time_ranges=whole_flight)
    figures = rrb.Tabs(
        rrb.Vertical(view["reference_angles"], view["attitude"], name="Angles (fig. 5, 8)"),
        rrb.Vertical(view["position/x"], view["position/y"], view["position/z"], name="Position (fig. 7)"),
        rrb.Vertical(view["thrust"], view["thrust_scale"], view["saturation"], name="Thrust (fig. 10)"),
        rrb.Vertical(view["virtual_input/x"], view["virtual_input/y"], view["virtual_input/z"], name="u_q"),
        rrb.Vertical(view["error"], view["iae"], view["timing"], name="Error, IAE, jitter"),
        rrb.Vertical(
            rrb.TimeSeriesView(origin=f"/{p}/link", name="Link"),
            rrb.TextLogView(origin=f"/events/{vehicle_id}", name="Events"),
            name="Link, events",
        ),
    )
    overview = rrb.Vertical(
        view["position/x"], view["attitude"], view["thrust"], view["error"], name="Overview"
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(scene, rrb.TextLogView(origin=f"/events/{vehicle_id}", name="Events"),
                                    row_shares=[3, 1]),
                       rrb.Tabs(overview, figures, name="Plots"), column_shares=[1, 1]),
        collapse_panels=True,
    )
