"""The joint plan's digest: what every part of a fleet must agree on before anything flies.

SHA-256 over the plan itself, not the mission file's bytes (a comment or a reordered key changes the
file, not the plan; a different planner or software version can change the plan with the same file):
the gcs version, the fleet's name, separation radii and fault policy, and per vehicle (fleet order) its
id, system id, tracker rate, the B-spline's degree, knot times and control points, and per pair the
separation certificate (certified bound, interval). Floats enter as their shortest round-trip repr
after rounding to 1e-9 (m, s): the planner is deterministic (same input, same solver, same result), and
the rounding keeps a last-bit difference in a printed figure from splitting the fleet.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

DIGEST_VERSION = 1


def _r(x: float) -> float:
    return round(float(x), 9) + 0.0  # + 0.0: -0.0 and 0.0 hash alike


def plan_document(res: Any, gcs_version: str) -> dict[str, Any]:
    """The canonical document the digest is taken over (a FleetPlanResult, gcs/planning/fleet.py)."""
    fleet = res.fleet
    vehicles = []
    for v, r in zip(fleet.vehicles, res.results, strict=True):
        plan = r.plan
        vehicles.append({
            "id": v.id, "system_id": v.system_id, "rate_hz": _r(v.mission.rate_hz),
            "degree": int(plan.degree), "knots_s": [_r(k) for k in plan.knots],
            "control_points_m": [[_r(c) for c in row] for row in plan.control_points],
        })
    pairs = [{"a": p.a, "b": p.b, "certified_min_scaled": _r(p.certified_min_scaled),
              "certified_min_distance_m": _r(p.certified_min_distance_m), "t_from_s": _r(p.t_from_s),
              "t_to_s": _r(p.t_to_s)} for p in res.report.pairs]
    return {"digest_version": DIGEST_VERSION, "gcs_version": gcs_version, "fleet": fleet.name,
            "separation_m": [_r(x) for x in fleet.settings.separation_m],
            "on_vehicle_fault": fleet.settings.on_vehicle_fault, "certified": bool(res.report.certified),
            "vehicles": vehicles, "pairs": pairs}


def plan_digest(res: Any, gcs_version: str) -> str:
    """Hex SHA-256 of the canonical JSON of plan_document."""
    text = json.dumps(plan_document(res, gcs_version), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()
