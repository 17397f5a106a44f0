"""Rerun dashboards of a flight: live (a TelemetrySink), from the Zenoh bus, or rebuilt from a flight folder.

rerun is imported only when a RerunDashboard is created (about 0.3 s).
"""

from gcs.dashboard.series import SERIES, entity_rows, series_entities

__all__ = ["SERIES", "entity_rows", "series_entities"]
