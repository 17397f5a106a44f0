"""BusSubscriber: every message of the bus (or of one vehicle), decoded, in arrival order.

Payloads that do not decode are counted and their reason kept; they never raise into Zenoh's thread.
"""

from __future__ import annotations

import queue
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from gcs.telemetry.config import TelemetryConfig
from protocols import bus


@dataclass(frozen=True)
class BusMessage:
    """One decoded message: which vehicle, which stream, the decoded value."""

    vehicle_id: str
    kind: str  # tick | event | link | flight | fleet (then vehicle_id is the fleet's key chunk)
    value: Any  # bus.TickMessage | bus.EventMessage | bus.LinkMessage | bus.FlightDescription | bus.FleetDescription


class BusSubscriber:
    """Subscribes to ``flatgcs/v1/<vehicle or *>/**``; messages() yields them in arrival order."""

    def __init__(self, config: TelemetryConfig, vehicle_id: str = "*", *, maxsize: int = 0) -> None:
        if vehicle_id != "*":
            bus.check_vehicle_id(vehicle_id)
        self._selector = f"{bus.KEY_ROOT}/{vehicle_id}/*"
        self._session = config.open_session()
        self._q: queue.Queue[BusMessage] = queue.Queue(maxsize)
        self.bad_payloads = 0
        self.last_error: str | None = None
        self._sub = self._session.declare_subscriber(self._selector, self._on_sample)
        self._closed = False

    def _on_sample(self, sample: Any) -> None:
        msg = self.decode_sample(str(sample.key_expr), sample.payload.to_bytes())
        if msg is not None:
            self._q.put(msg)

    def decode_sample(self, key_expr: str, payload: bytes) -> BusMessage | None:
        """Decode one sample; None (counted) if the key or payload is not valid."""
        try:
            vid, kind = bus.parse_key(key_expr)
            return BusMessage(vid, kind, bus.decode(kind, payload))
        except ValueError as exc:
            self.bad_payloads += 1
            self.last_error = str(exc)
            return None

    def request_flights(self, timeout_s: float = 2.0) -> list[BusMessage]:
        """Ask every running ground station for its flight description (for a late-joining dashboard)."""
        return self.request("flight", timeout_s)

    def request_fleets(self, timeout_s: float = 1.0) -> list[BusMessage]:
        """Ask every running ground station for its fleet description (``flatgcs/v1/*/fleet``); their
        BusMessage.vehicle_id is the fleet's key chunk (protocols.bus.fleet_key_chunk)."""
        return self.request("fleet", timeout_s) if self._selector == f"{bus.KEY_ROOT}/*/*" else []

    def request(self, kind: str, timeout_s: float) -> list[BusMessage]:
        """Query ``<selector>/<kind>`` (the publishers' queryables) and decode the replies."""
        sel = self._selector[: -len("*")] + kind
        out = []
        for reply in self._session.get(sel, timeout=timeout_s):
            ok = getattr(reply, "ok", None)
            if ok is None:
                continue
            msg = self.decode_sample(str(ok.key_expr), ok.payload.to_bytes())
            if msg is not None:
                out.append(msg)
        return out

    def get(self, timeout_s: float | None = None) -> BusMessage | None:
        """The next message, or None after timeout_s."""
        try:
            return self._q.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def messages(self, idle_timeout_s: float) -> Iterator[BusMessage]:
        """Yield messages until none arrives for idle_timeout_s."""
        while (m := self.get(idle_timeout_s)) is not None:
            yield m

    def close(self) -> None:
        """Undeclare and close the session; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._sub.undeclare()
        self._session.close()

    def __enter__(self) -> BusSubscriber:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
