"""Replay a fleet folder (FLIGHT/fleet.json and one single-flight folder per vehicle) into ONE recording.

Each vehicle's folder is read exactly as `gcs replay` reads a single flight (gcs/dashboard/flight_dir.py);
the fleet description comes from fleet.json (names, radii, the certified minimum per pair); the vehicles'
ticks, events and link samples are fed in flight-time order across the fleet, so the separation series
join the vehicles at the same instants as they would live; each vehicle's verdict closes its status log.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from gcs.dashboard.flight_dir import FlightDirError, RecordedFlight, load_flight_dir
from protocols.bus import FleetDescription, FleetPair

FLEET_FILE = "fleet.json"


def is_fleet_dir(folder: Path) -> bool:
    """A fleet flight's folder: it holds fleet.json (docs/flight-record.md, "Fleet flights")."""
    return (Path(folder) / FLEET_FILE).is_file()


def read_fleet_json(folder: Path) -> dict[str, Any]:
    path = Path(folder) / FLEET_FILE
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise FlightDirError(f"{path}: {exc}; pass the folder `gcs fly FLEET.yaml` wrote") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("vehicles"), list) or not doc["vehicles"]:
        raise FlightDirError(f"{path}: field 'vehicles' is not a non-empty list; is this a fleet folder?")
    return doc


def fleet_from_json(doc: dict[str, Any]) -> FleetDescription:
    """The fleet description of a fleet.json (what `gcs fly` published on the bus)."""
    pairs = []
    for p in doc.get("pairs", []):
        interval = p.get("certified_closest_interval_s") or [None, None]
        pairs.append(FleetPair(p["a"], p["b"], p.get("certified_min_scaled"), p.get("certified_min_distance_m"),
                               interval[0], interval[1]))
    return FleetDescription(fleet=str(doc.get("fleet", "fleet")), vehicle_ids=tuple(v["id"] for v in doc["vehicles"]),
                            separation_m=tuple(float(r) for r in doc["separation_m"]), pairs=tuple(pairs),
                            on_vehicle_fault=str(doc.get("on_vehicle_fault", "land_all")))


def load_fleet_dir(folder: Path) -> tuple[dict[str, Any], dict[str, RecordedFlight]]:
    """fleet.json and every vehicle's recorded flight (fleet order)."""
    doc = read_fleet_json(folder)
    recs = {}
    for v in doc["vehicles"]:
        sub = Path(folder) / str(v.get("folder", v["id"]))
        if not sub.is_dir():
            raise FlightDirError(f"{sub}: vehicle {v['id']}'s folder is missing from the fleet folder {folder}")
        recs[v["id"]] = load_flight_dir(sub)
    return doc, recs


def feed_fleet(recs: dict[str, RecordedFlight], sink_for: Any) -> None:
    """Every vehicle's events, link samples and ticks through sink_for(vid), in flight-time order across
    the fleet (at one time: events, then link samples, then ticks; vehicles in fleet order)."""
    items = []
    for i, (vid, rec) in enumerate(recs.items()):
        items += [(e.t_s, 0, i, vid, e) for e in rec.events]
        items += [(x.t_s, 1, i, vid, x) for x in rec.links]
        items += [(s.t_s, 2, i, vid, s) for s in rec.ticks]
    items.sort(key=lambda r: r[:3])
    for _, kind, _, vid, obj in items:
        sink = sink_for(vid)
        (sink.publish_event, sink.publish_link, sink.publish_tick)[kind](obj)


def replay_fleet(folder: Path, target: Any) -> tuple[dict[str, Any], dict[str, RecordedFlight]]:
    """Rebuild a fleet's dashboard into target (a DashboardTarget): one recording, every vehicle."""
    from gcs.dashboard.fleet_recorder import FleetDashboard

    doc, recs = load_fleet_dir(folder)
    board = FleetDashboard(target, fleet_from_json(doc), blocking=True)
    try:
        for vid, rec in recs.items():
            sink = board.vehicle(vid)
            if rec.flight is not None:
                sink.set_flight(rec.flight)
            if rec.truth_p_W is not None:
                sink.publish_truth(rec.ticks, rec.truth_p_W)
        feed_fleet(recs, board.vehicle)
        for v in doc["vehicles"]:
            board.status(v["id"], verdict_line(v), "INFO" if v.get("completed") else "ERROR")
    finally:
        board.close()
    return doc, recs


def verdict_line(v: dict[str, Any]) -> str:
    """A vehicle's verdict as fleet.json gives it, for the status log."""
    done = "completed" if v.get("completed") else "NOT completed"
    by_policy = "; asked to land by the fleet's fault policy" if v.get("asked_to_land_by_policy") else ""
    return f"[verdict] {done} (exit {v.get('exit_code')}: {v.get('exit_reason')}){by_policy}"
