"""One Zenoh session for every vehicle of a fleet flight (gcs/runtime/fleet_fly.py).

Each vehicle's ZenohPublisher (gcs/telemetry/zenoh_pub.py) asks its config for a session and closes it
at the end of its flight. A SharedBus stands in for that config: every publisher gets the one session
the fleet opened (each declares its own keys, ``flatgcs/v1/<vehicle id>/...``), its close() does
nothing, and the fleet closes the session once every vehicle is done. So one endpoint (default
tcp/127.0.0.1:7447) carries the whole fleet and a dashboard needs one connection.
"""

from __future__ import annotations

from typing import Any


class _Borrowed:
    """A session lent to one publisher: everything but close() goes to the real session."""

    def __init__(self, session: Any) -> None:
        self._session = session

    def __getattr__(self, name: str) -> Any:
        return getattr(self._session, name)

    def close(self) -> None:  # the fleet closes the real session
        return None


class SharedBus:
    """Looks like a TelemetryConfig to FlightSinks.open: ``open_session()`` lends the one session."""

    def __init__(self, config: Any) -> None:
        self.config = config
        self.queue_size = config.queue_size
        self.listen = config.listen
        self._session = config.open_session()  # TelemetryError (port in use, bad config) before any flight

    def open_session(self) -> _Borrowed:
        return _Borrowed(self._session)

    def close(self) -> None:
        self._session.close()
