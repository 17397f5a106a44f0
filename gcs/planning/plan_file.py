"""plan.json: a versioned, documented file of a plan (docs/plan-file.md); scipy's BSpline reads the curve."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from gcs.errors import GcsError
from gcs.planning import PlanResult
from gcs.planning.plan import Plan

PLAN_FILE_VERSION = 1


def plan_to_dict(result: PlanResult) -> dict[str, Any]:
    """The plan.json content (schema version PLAN_FILE_VERSION)."""
    r, d, dr = result.report, result.design, result.design_report
    dense = asdict(r.dense)
    dense["violations"] = list(r.dense.violations)
    return {
        "plan_file_version": PLAN_FILE_VERSION,
        "mission": result.mission.name,
        "frame": "world z-up, metres, seconds",
        "degree": result.plan.degree,
        "knots": [float(v) for v in result.plan.knots],
        "control_points": [[float(v) for v in row] for row in result.plan.control_points],
        "waypoint_times": list(result.plan.waypoint_times_s),
        "report": {
            "ok": result.ok,
            "constraint_mode": r.mode,
            "cost": r.cost,
            "solver": r.solver,
            "solver_status": r.solver_status,
            "duality_gap": r.duality_gap,
            "duality_gap_rel": r.duality_gap_rel,
            "cone_backoff": r.cone_backoff,
            "iterations": r.iterations,
            "solve_time_s": r.solve_time_s,
            "build_time_s": r.build_time_s,
            "plan_time_s": r.plan_time_s,
            "dense_check": dense,
        },
        "design": {
            "eps_c_deg": math.degrees(d.eps_c),
            "eps_c_min_deg": dr.eps_c_min_deg,
            "eps_c_derived": dr.eps_c_derived,
            "eps_c_design_min_deg": dr.eps_c_design_min_deg,
            "U_m_s2": list(d.U),
            "K1": list(d.k1),
            "K2": list(d.k2),
            "thrust_limit_m_s2": d.thrust_limit_m_s2,
            "thrust_limit_min_m_s2": dr.thrust_limit_min_m_s2,
            "g_m_s2": d.g,
            "max_abs_acc_m_s2": list(dr.max_abs_acc_m_s2),
            "authority_margin": dr.authority_margin,
            "tilt_bound_deg": dr.tilt_bound_deg,
            "thrust_bound_m_s2": dr.thrust_bound_m_s2,
        },
    }


def write_plan(result: PlanResult, path: Path) -> None:
    """Write plan.json atomically (a temporary file renamed into place)."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(plan_to_dict(result), indent=1) + "\n")
        tmp.replace(path)
    except OSError as exc:
        raise GcsError(f"cannot write the plan to {path}: {exc.strerror}; choose a writable --out path") from None


def read_plan(path: Path) -> Plan:
    """Read the curve back from a plan.json."""
    try:
        data = json.loads(path.read_text())
        if data.get("plan_file_version") != PLAN_FILE_VERSION:
            version = data.get("plan_file_version")
            raise GcsError(f"{path}: plan_file_version {version!r} is not {PLAN_FILE_VERSION}; re-run gcs plan")
        return Plan(
            degree=int(data["degree"]),
            knots=np.asarray(data["knots"], dtype=float),
            control_points=np.asarray(data["control_points"], dtype=float),
            waypoint_times_s=tuple(float(t) for t in data["waypoint_times"]),
        )
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise GcsError(f"cannot read the plan file {path}: {exc}; re-run gcs plan --out {path}") from None
