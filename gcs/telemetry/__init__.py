"""Telemetry bus: the flight loop's samples published over Zenoh (keys and schemas in protocols.bus).

Heavy imports (zenoh) happen only when a ZenohPublisher or a subscriber is created.
"""

from gcs.telemetry.config import TelemetryConfig
from gcs.telemetry.sink import NullSink, TelemetrySink
from gcs.telemetry.worker import SinkStats

__all__ = ["NullSink", "SinkStats", "TelemetryConfig", "TelemetrySink", "ZenohPublisher"]


def __getattr__(name: str) -> object:
    if name == "ZenohPublisher":
        from gcs.telemetry.zenoh_pub import ZenohPublisher

        return ZenohPublisher
    raise AttributeError(f"module 'gcs.telemetry' has no attribute {name!r}")
