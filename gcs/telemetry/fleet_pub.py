"""FleetPublisher: a fleet's description on the Zenoh bus, published once and served on query.

Key ``flatgcs/v1/<fleet_key_chunk(name)>/fleet`` (protocols/bus.py, docs/telemetry.md). A dashboard that
starts after the fleet took off asks ``session.get("flatgcs/v1/*/fleet")`` and the queryable answers, so
a late dashboard still knows the vehicles belong together, the separation radii and the certified bounds.
"""

from __future__ import annotations

from typing import Any

from protocols import bus


class FleetPublisher:
    """Publishes one FleetDescription on a session the caller lends (``config.open_session()``)."""

    def __init__(self, config: Any, fleet: bus.FleetDescription) -> None:
        import zenoh

        self.fleet = fleet
        self.key = bus.key(bus.fleet_key_chunk(fleet.fleet), "fleet")
        self._payload = bus.encode_fleet(fleet)
        self._session = config.open_session()
        self._pub = self._session.declare_publisher(self.key, congestion_control=zenoh.CongestionControl.BLOCK)
        self._queryable = self._session.declare_queryable(self.key, self._on_query)
        self._pub.put(self._payload)
        self._closed = False

    def _on_query(self, query: Any) -> None:
        query.reply(self.key, self._payload)

    def close(self) -> None:
        """Undeclare the publisher and the queryable; close the (possibly lent) session; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._pub.undeclare()
        self._queryable.undeclare()
        self._session.close()
