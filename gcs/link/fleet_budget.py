"""Shared links: how many vehicles one serial radio or one Crazyradio carries at a loop rate.

Serial (a multipoint MAVLink radio at `baud`): each vehicle needs its flight_budget (gcs/link/budget.py:
its setpoints up; its telemetry at the loop rate, HEARTBEAT, SYS_STATUS and TIMESYNC down; the ground
station's HEARTBEAT and TIMESYNC counted per vehicle, which is a little conservative); they fit if the
sums each way are within the same usable 80 % of baud / 10.

Crazyradio (one dongle, `gcs bridge crazyradio` per vehicle): the radio is half duplex, every packet up
is answered by an acknowledgement that can carry one packet down, and the dongle polls with empty packets
when it has nothing to send; so a vehicle costs max(up, down) exchanges a second: up = the loop rate of
setpoints + cflib's 10 Hz latency ping, down = the bridge's two log blocks at the loop rate + the ping's
answers. A dongle carries about 500 exchanges a second (docs/radio.md); 80 % of it is usable.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from gcs.link.budget import TELEMETRY_STREAMS, USABLE_FRACTION, flight_budget

CRAZYRADIO_PACKETS_S = 500.0  # exchanges a second of one Crazyradio PA at 2 Mbit/s (docs/radio.md)
PING_HZ = 10.0  # cflib's link-quality ping, each way
LOG_BLOCKS = 2  # the bridge's log blocks (state; attitude, battery and rates), each at the loop rate
BUDGET_RATES = (500, 250, 200, 125, 100, 50, 40, 25, 20, 10)  # Hz: the rates a refusal may suggest
NO_QUATERNION = ("ATTITUDE", "LOCAL_POSITION_NED")  # the streams the flight needs


def _serial_need(rate_hz: float, signing: bool, baud: int, quaternion: bool) -> tuple[float, float, float]:
    kinds = TELEMETRY_STREAMS if quaternion else NO_QUATERNION
    b = flight_budget(rate_hz, rate_hz, signing, baud, dict.fromkeys(kinds, rate_hz))
    assert b.capacity_bytes_s is not None
    return b.up_bytes_s, b.down_bytes_s, USABLE_FRACTION * b.capacity_bytes_s


def serial_vehicles(rate_hz: float, baud: int, signing: bool = False, quaternion: bool = False) -> int:
    """How many vehicles one serial radio at baud carries at rate_hz (telemetry at the loop rate)."""
    up, down, usable = _serial_need(rate_hz, signing, baud, quaternion)
    return math.floor(usable / max(up, down))


def crazyradio_exchanges_s(rate_hz: float) -> float:
    """Radio exchanges a second one vehicle needs through the bridge at rate_hz."""
    return max(rate_hz + PING_HZ, LOG_BLOCKS * rate_hz + PING_HZ)


def crazyradio_vehicles(rate_hz: float) -> int:
    """How many vehicles one Crazyradio dongle carries at rate_hz."""
    return math.floor(USABLE_FRACTION * CRAZYRADIO_PACKETS_S / crazyradio_exchanges_s(rate_hz))


@dataclass(frozen=True)
class SharedLink:
    """Vehicles on one radio: a serial device (baud) or a Crazyradio dongle (baud None)."""

    where: str  # the device path or the dongle URI
    vehicle_ids: tuple[str, ...]
    rate_hz: float
    baud: int | None = None  # serial only
    signing: bool = False


def shared_link_problem(link: SharedLink) -> str | None:
    """One line refusing a shared link whose vehicles do not fit, with what would fit; None if they fit."""
    n = len(link.vehicle_ids)
    if link.baud is not None:
        def fits(rate: float) -> int:
            return serial_vehicles(rate, link.baud, link.signing)  # type: ignore[arg-type]
        what = f"the serial radio {link.where} at {link.baud} baud" + (" (signed)" if link.signing else "")
    else:
        fits = crazyradio_vehicles
        what = f"the Crazyradio {link.where} (about {CRAZYRADIO_PACKETS_S:.0f} packets/s, 80 % usable)"
    carried = fits(link.rate_hz)
    if n <= carried:
        return None
    slower = next((r for r in BUDGET_RATES if r < link.rate_hz and fits(r) >= n), None)
    ids = ", ".join(link.vehicle_ids)
    how = f"fly all {n} at tracker.rate_hz <= {slower:g}" if slower else "no listed rate carries them all"
    split = (f", or split them over {math.ceil(n / carried)} links" if carried else
             " (not even one vehicle fits at this rate)")
    return (f"link budget: {n} vehicles ({ids}) at {link.rate_hz:g} Hz do not fit on {what}: it carries "
            f"{carried} at {link.rate_hz:g} Hz; {how}{split}")


def shared_links(vehicles: Iterable[tuple[str, str, str | None, bool]], rate_hz: float) -> list[SharedLink]:
    """Group (id, link url, crazyradio dongle or None, signed) by the radio they share (only links with > 1)."""
    from gcs.errors import LinkError
    from gcs.link.url import parse_link_url

    groups: dict[tuple[str, int | None, bool], list[str]] = {}
    for vid, url, dongle, signed in vehicles:
        if dongle is not None:
            groups.setdefault((dongle, None, False), []).append(vid)
            continue
        try:
            spec = parse_link_url(url)
        except LinkError:
            continue  # the flight's own check names a bad URL
        if spec.scheme == "serial" and spec.path:
            groups.setdefault((spec.path, spec.baud, signed), []).append(vid)
    return [SharedLink(where=w, vehicle_ids=tuple(ids), rate_hz=rate_hz, baud=b, signing=s)
            for (w, b, s), ids in groups.items() if len(ids) > 1]


def fleet_link_problems(fleet: object) -> list[str]:
    """The refusals for a gcs.mission.fleet.Fleet's shared links (empty: every shared link carries its vehicles)."""
    vs = fleet.vehicles  # type: ignore[attr-defined]
    rate = vs[0].mission.rate_hz
    items = [(v.id, v.mission.link.url, v.crazyradio, v.mission.link.key_file is not None) for v in vs]
    return [p for link in shared_links(items, rate) if (p := shared_link_problem(link)) is not None]
