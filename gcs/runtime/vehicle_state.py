"""The vehicle's state as the ground station knows it, assembled from MAVLink telemetry."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from gcs.types import VehicleState
from protocols.vehicle_telemetry import paper_state_from_attitude, world_state_from_local_position_ned


@dataclass
class StreamStat:
    """Arrivals of one message type: count and first/last receive times (ground-station clock)."""

    count: int = 0
    first_s: float = 0.0
    last_s: float = 0.0

    def seen(self, t_s: float) -> None:
        if self.count == 0:
            self.first_s = t_s
        self.count += 1
        self.last_s = t_s

    def rate_hz(self) -> float:
        span = self.last_s - self.first_s
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


RESTART_JUMP_MS = 500  # a time_boot_ms this far behind the last one is a restart, not reordering


@dataclass
class TelemetryState:
    """Latest ATTITUDE and LOCAL_POSITION_NED (converted to the paper's conventions) and stream stats."""

    rpy: tuple[float, float, float] | None = None
    p_W: tuple[float, float, float] | None = None
    v_W: tuple[float, float, float] | None = None
    attitude_time_ms: int = -1
    position_time_ms: int = -1
    position_rx_s: float = float("-inf")  # ground-station clock when the last position arrived
    system_status: int | None = None
    heartbeats: int = 0  # vehicle HEARTBEATs folded in
    invalid_samples: int = 0  # ATTITUDE / LOCAL_POSITION_NED with a non-finite field: ignored
    stale_samples: int = 0  # ATTITUDE / LOCAL_POSITION_NED older than the last one (reordered, duplicated): ignored
    restart: str | None = None  # set once time_boot_ms jumps back by more than RESTART_JUMP_MS: the vehicle restarted
    streams: dict[str, StreamStat] = field(default_factory=dict)

    def update(self, msg: Any, rx_s: float) -> bool:
        """Fold one message in; True if it was a new LOCAL_POSITION_NED (the tick's state sample)."""
        kind = msg.get_type()
        self.streams.setdefault(kind, StreamStat()).seen(rx_s)
        if kind == "ATTITUDE" and not _finite(msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed,
                                              msg.yawspeed):
            self.invalid_samples += 1  # a NaN or infinite value never reaches the tracker (or the wire)
            return False
        if kind == "LOCAL_POSITION_NED" and not _finite(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz):
            self.invalid_samples += 1
            return False
        if kind in ("ATTITUDE", "LOCAL_POSITION_NED") and not self._fresh(kind, int(msg.time_boot_ms)):
            return False
        if kind == "ATTITUDE":
            rpy, _ = paper_state_from_attitude(
                msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed
            )
            self.rpy = rpy
            self.attitude_time_ms = int(msg.time_boot_ms)
        elif kind == "LOCAL_POSITION_NED":
            self.p_W, self.v_W = world_state_from_local_position_ned(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            new = int(msg.time_boot_ms) > self.position_time_ms
            self.position_time_ms = max(self.position_time_ms, int(msg.time_boot_ms))
            self.position_rx_s = rx_s
            return new
        elif kind == "HEARTBEAT":
            self.system_status = int(msg.system_status)
            self.heartbeats += 1
        return False

    def _fresh(self, kind: str, t_ms: int) -> bool:
        """False for a sample older than the last of its kind (reordered or duplicated on the way); a jump
        back by more than RESTART_JUMP_MS means a new vehicle process (or a firmware that reset its clock)."""
        last = self.attitude_time_ms if kind == "ATTITUDE" else self.position_time_ms
        if t_ms >= last:
            return True
        if last - t_ms > RESTART_JUMP_MS and self.restart is None:
            self.restart = f"{kind} time_boot_ms went back from {last} to {t_ms} ms"
        self.stale_samples += 1
        return False

    def state(self) -> VehicleState | None:
        """The latest full state, or None until both attitude and position arrived."""
        if self.rpy is None or self.p_W is None or self.v_W is None:
            return None
        return VehicleState(
            t_s=self.position_time_ms / 1000.0, p_W=self.p_W, v_W=self.v_W,
            roll=self.rpy[0], pitch=self.rpy[1], yaw=self.rpy[2],
        )
