"""Link budget: the bytes per second a flight needs each way, against what the link carries.

Frame sizes come from encoding real frames with the project's MAVLink 2 codec (all fields non-zero,
so no payload trimming), plus 13 bytes per frame when signing is on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

from protocols.mavlink_dialect import new_codec

SIGNATURE_BYTES = 13  # MAVLink 2 signing: link id (1) + timestamp (6) + signature (6)
SERIAL_BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop
USABLE_FRACTION = 0.8  # of the raw capacity: headroom for retries, parameters, status text


@cache
def frame_bytes(kind: str) -> int:
    """Length of one unsigned MAVLink 2 frame of this message type, all fields non-zero."""
    c = new_codec(255, 190)
    msgs = {
        "SET_ATTITUDE_TARGET": lambda: c.set_attitude_target_encode(1, 1, 1, 3, [1, 0.1, 0.1, 0.1], 0.1, 0.1, 0.1, 0.6),
        "ATTITUDE": lambda: c.attitude_encode(1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1),
        "ATTITUDE_QUATERNION": lambda: c.attitude_quaternion_encode(1, 1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, [1, 1, 1, 1]),
        "LOCAL_POSITION_NED": lambda: c.local_position_ned_encode(1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1),
        "HEARTBEAT": lambda: c.heartbeat_encode(2, 8, 1, 1, 4),
        "SYS_STATUS": lambda: c.sys_status_encode(1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1),
        "TIMESYNC": lambda: c.timesync_encode(1, 1),
    }
    return len(msgs[kind]().pack(c))


@dataclass(frozen=True)
class Budget:
    """Bytes per second each way; capacity None = not limited by the link (UDP, TCP on loopback)."""

    up_bytes_s: float
    down_bytes_s: float
    capacity_bytes_s: float | None

    @property
    def fits(self) -> bool:
        if self.capacity_bytes_s is None:
            return True
        usable = USABLE_FRACTION * self.capacity_bytes_s
        return self.up_bytes_s <= usable and self.down_bytes_s <= usable


def flight_budget(rate_hz: float, telemetry_hz: float, signing: bool, baud: int | None) -> Budget:
    """Needs of a flight: setpoints + HEARTBEAT + TIMESYNC up; ATTITUDE(+_QUATERNION) + LOCAL_POSITION_NED
    at telemetry_hz, HEARTBEAT, SYS_STATUS (2 Hz) and TIMESYNC down."""
    extra = SIGNATURE_BYTES if signing else 0

    def f(kind: str) -> int:
        return frame_bytes(kind) + extra

    up = rate_hz * f("SET_ATTITUDE_TARGET") + f("HEARTBEAT") + f("TIMESYNC")
    down = (
        telemetry_hz * (f("ATTITUDE") + f("ATTITUDE_QUATERNION") + f("LOCAL_POSITION_NED"))
        + f("HEARTBEAT") + 2 * f("SYS_STATUS") + f("TIMESYNC")
    )
    cap = baud / SERIAL_BITS_PER_BYTE if baud else None
    return Budget(up_bytes_s=up, down_bytes_s=down, capacity_bytes_s=cap)


def highest_rate_that_fits(signing: bool, baud: int, rates: tuple[float, ...] = (500, 250, 200, 125, 100, 50, 40,
                                                                                  25, 20, 10)) -> float | None:
    """The highest loop rate (telemetry at the same rate) whose budget fits the baud rate."""
    for r in rates:
        if flight_budget(r, r, signing, baud).fits:
            return r
    return None


def budget_problem(rate_hz: float, telemetry_hz: float, signing: bool, baud: int | None, where: str) -> str | None:
    """A one-line refusal naming the need, the capacity and the highest rate that fits; None if it fits."""
    b = flight_budget(rate_hz, telemetry_hz, signing, baud)
    if b.fits or baud is None:
        return None
    best = highest_rate_that_fits(signing, baud)
    need = max(b.up_bytes_s, b.down_bytes_s)
    hint = f"use tracker.rate_hz <= {best:g}" if best else "use a faster radio"
    return (f"link budget: {rate_hz:g} Hz needs {math.ceil(need)} B/s but {where} at {baud} baud carries "
            f"{USABLE_FRACTION * b.capacity_bytes_s:.0f} B/s usable; {hint} or a faster baud rate")
