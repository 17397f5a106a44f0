"""Zenoh session configuration: a loopback-only peer by default, or the user's JSON5 file / endpoints.

Default (publisher side): a peer listening on tcp/127.0.0.1:7447, connecting nowhere, multicast and
gossip scouting off, so no router is needed and nothing leaves the machine. A subscriber on the same
machine connects to that endpoint. To reach a Zenoh router (dashboards on other machines), pass
``connect=("tcp/ROUTER:7447",)`` or a whole JSON5 file with ``config_file``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.errors import GcsError

DEFAULT_PORT = 7447


class TelemetryError(GcsError):
    """A telemetry configuration or session the user can fix (bad JSON5 file, endpoint in use)."""


def loopback_endpoint(port: int = DEFAULT_PORT) -> str:
    """``tcp/127.0.0.1:<port>``."""
    if not 0 < int(port) < 65536:
        raise TelemetryError(f"port {port!r} is outside 1..65535; choose another --port")
    return f"tcp/127.0.0.1:{int(port)}"


def _check_endpoint(ep: str) -> str:
    if not isinstance(ep, str) or "/" not in ep or ep.startswith("/") or any(c.isspace() for c in ep):
        raise TelemetryError(f"Zenoh endpoint {ep!r} is not of the form PROTO/HOST:PORT (e.g. tcp/127.0.0.1:7447)")
    return ep


@dataclass(frozen=True)
class TelemetryConfig:
    """How the ground station (or a dashboard) joins the Zenoh bus.

    config_file, if set, is used as is (JSON5) and the other fields are ignored.
    queue_size bounds the hand-off queue between the loop and the publishing thread.
    """

    listen: tuple[str, ...] = (loopback_endpoint(DEFAULT_PORT),)
    connect: tuple[str, ...] = ()
    mode: str = "peer"
    config_file: Path | None = None
    queue_size: int = 8192

    def __post_init__(self) -> None:
        for ep in (*self.listen, *self.connect):
            _check_endpoint(ep)
        if self.mode not in ("peer", "client"):
            raise TelemetryError(f"Zenoh mode {self.mode!r} must be 'peer' or 'client'")
        if self.queue_size < 1:
            raise TelemetryError(f"queue_size {self.queue_size} must be >= 1")

    @classmethod
    def loopback_publisher(cls, port: int = DEFAULT_PORT) -> TelemetryConfig:
        """The embedded default: a peer listening on 127.0.0.1:<port>."""
        return cls(listen=(loopback_endpoint(port),))

    @classmethod
    def loopback_subscriber(cls, port: int = DEFAULT_PORT) -> TelemetryConfig:
        """A peer that listens nowhere and connects to the ground station on 127.0.0.1:<port>."""
        return cls(listen=(), connect=(loopback_endpoint(port),))

    @classmethod
    def for_router(cls, *endpoints: str) -> TelemetryConfig:
        """A client of one or more Zenoh routers (e.g. ``tcp/10.0.0.2:7447``)."""
        return cls(mode="client", listen=(), connect=tuple(endpoints))

    @classmethod
    def from_file(cls, path: Path | str) -> TelemetryConfig:
        """Use the user's JSON5 configuration file as is (checked when the session opens)."""
        p = Path(path)
        if not p.is_file():
            raise TelemetryError(f"Zenoh config file {str(p)!r} does not exist; pass an existing JSON5 file")
        return cls(listen=(), config_file=p)

    def as_json5(self) -> str:
        """The JSON5 text handed to zenoh.Config.from_json5 (JSON is valid JSON5)."""
        if self.config_file is not None:
            try:
                return self.config_file.read_text()
            except OSError as exc:
                raise TelemetryError(f"cannot read Zenoh config {str(self.config_file)!r}: {exc.strerror}") from None
        conf: dict[str, Any] = {
            "mode": self.mode,
            "listen": {"endpoints": list(self.listen)},
            "connect": {"endpoints": list(self.connect)},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        }
        return json.dumps(conf)

    def open_session(self) -> Any:
        """Open a zenoh.Session with this configuration; TelemetryError with the reason if it fails."""
        import zenoh

        text = self.as_json5()
        try:
            conf = zenoh.Config.from_json5(text)
        except Exception as exc:  # zenoh raises its own ZError
            raise TelemetryError(f"invalid Zenoh configuration: {exc}") from None
        try:
            return zenoh.open(conf)
        except Exception as exc:
            where = ", ".join(self.listen) or "(no listen endpoint)"
            reason = str(exc)
            if "Address already in use" in reason:
                reason = "the address is in use"
            raise TelemetryError(
                f"cannot open the Zenoh session (listen {where}): {reason[:200]}; pick a free port or fix the config"
            ) from None

