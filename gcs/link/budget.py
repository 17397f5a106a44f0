"""Link budget: the bytes per second a flight needs each way, against what the link carries.

Frame sizes come from encoding real frames with the project's MAVLink 2 codec (all fields non-zero,
so no payload trimming), plus 13 bytes per frame when signing is on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache

from protocols.mavlink_dialect import new_codec

SIGNATURE_BYTES = 13  # MAVLink 2 signing: link id (1) + timestamp (6) + signature (6)
SERIAL_BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop
USABLE_FRACTION = 0.8  # of the raw capacity: headroom for retries, parameters, status text
TELEMETRY_STREAMS = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED")
"""The streams that scale with the loop rate; the vehicle may turn any of them off (rate 0)."""
REQUIRED_STREAMS = ("ATTITUDE", "LOCAL_POSITION_NED")  # the flight needs these at the loop rate
BUDGET_RATES = (500, 250, 200, 125, 100, 50, 40, 25, 20, 10)  # Hz: loop rates the refusal may suggest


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


def flight_budget(rate_hz: float, telemetry_hz: float, signing: bool, baud: int | None,
                  streams: Mapping[str, float] | None = None) -> Budget:
    """Needs of a flight: setpoints + HEARTBEAT + TIMESYNC up; the telemetry streams, HEARTBEAT, SYS_STATUS
    (2 Hz) and TIMESYNC down. ``streams`` maps each of TELEMETRY_STREAMS to its rate [Hz] (e.g. as measured
    in preflight; a missing or 0 entry = not streamed); None = all three at telemetry_hz."""
    extra = SIGNATURE_BYTES if signing else 0
    if streams is None:
        streams = dict.fromkeys(TELEMETRY_STREAMS, telemetry_hz)

    def f(kind: str) -> int:
        return frame_bytes(kind) + extra

    up = rate_hz * f("SET_ATTITUDE_TARGET") + f("HEARTBEAT") + f("TIMESYNC")
    down = (
        sum(max(0.0, streams.get(k, 0.0)) * f(k) for k in TELEMETRY_STREAMS)
        + f("HEARTBEAT") + 2 * f("SYS_STATUS") + f("TIMESYNC")
    )
    cap = baud / SERIAL_BITS_PER_BYTE if baud else None
    return Budget(up_bytes_s=up, down_bytes_s=down, capacity_bytes_s=cap)


def highest_rate_that_fits(signing: bool, baud: int, rates: tuple[float, ...] = BUDGET_RATES,
                           kinds: tuple[str, ...] = TELEMETRY_STREAMS) -> float | None:
    """The highest loop rate whose budget fits the baud rate, with the streams ``kinds`` at the loop rate."""
    for r in rates:
        if flight_budget(r, r, signing, baud, dict.fromkeys(kinds, r)).fits:
            return r
    return None


def budget_problem(rate_hz: float, telemetry_hz: float, signing: bool, baud: int | None, where: str,
                   streams: Mapping[str, float] | None = None) -> str | None:
    """A one-line refusal naming the need, the capacity and the highest rate that fits; None if it fits.

    ``streams``: the measured rate of each telemetry stream (see flight_budget); the suggestion then
    assumes the streams that are on follow the loop rate."""
    b = flight_budget(rate_hz, telemetry_hz, signing, baud, streams)
    if b.fits or baud is None or b.capacity_bytes_s is None:
        return None
    kinds = TELEMETRY_STREAMS if streams is None else tuple(
        k for k in TELEMETRY_STREAMS if k in REQUIRED_STREAMS or streams.get(k, 0) > 0)
    best = highest_rate_that_fits(signing, baud, kinds=kinds)
    usable = USABLE_FRACTION * b.capacity_bytes_s
    hint = f"use tracker.rate_hz <= {best:g}" if best else "use a faster radio"
    if b.up_bytes_s > usable:
        need, what = b.up_bytes_s, f"{rate_hz:g} Hz of setpoints needs"
    else:
        need = b.down_bytes_s
        rates = (", ".join(f"{k} {streams.get(k, 0.0):.0f} Hz" for k in kinds) if streams is not None
                 else f"{telemetry_hz:g} Hz")
        what = f"{rate_hz:g} Hz: telemetry ({rates}) needs"
        hint = f"lower the vehicle's stream rates to the loop rate and {hint}"
    return (f"link budget: {what} {math.ceil(need)} B/s but {where} at {baud} baud carries "
            f"{usable:.0f} B/s usable; {hint} or a faster baud rate")
