"""Build the one-off flight description (protocols.bus.FlightDescription) from a plan and its design."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from gcs.control.design import Design
from protocols.bus import FlightDescription, Vec3
from protocols.loco_room import DEFAULT_ANCHORS_W

# The default Loco room is shared with the emulator (protocols/loco_room.py); a mission may give its own.
DEFAULT_ROOM_MIN_W: Vec3 = (-2.0, -2.0, 0.0)
DEFAULT_ROOM_MAX_W: Vec3 = (2.0, 2.0, 3.0)


def room_box(anchors_W: Sequence[Vec3], floor_z_m: float) -> tuple[Vec3, Vec3]:
    """The room drawn in the 3D view: the anchors' horizontal extent, from the floor to the highest anchor."""
    a = np.asarray(anchors_W, dtype=float)
    lo, hi = a.min(axis=0), a.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(floor_z_m)), (float(hi[0]), float(hi[1]), float(max(hi[2], floor_z_m)))


class PlanCurve(Protocol):
    """What the description needs from a plan (gcs.planning.Plan satisfies it)."""

    @property
    def t0_s(self) -> float: ...

    @property
    def tf_s(self) -> float: ...

    def evaluate(self, t: np.ndarray, order: int = 0) -> np.ndarray: ...


def flight_description(
    *,
    vehicle_id: str,
    mission: str,
    plan: PlanCurve,
    design: Design,
    waypoints_W: Sequence[Vec3],
    waypoint_times_s: Sequence[float],
    eps_d: float,
    delta_g_m_s2: float,
    rate_hz: float,
    anchors_W: Sequence[Vec3] = DEFAULT_ANCHORS_W,
    room: tuple[Vec3, Vec3] | None = (DEFAULT_ROOM_MIN_W, DEFAULT_ROOM_MAX_W),
    plan_step_s: float = 0.05,
) -> FlightDescription:
    """The description a dashboard needs: scene (room, anchors, waypoints, plan) and the limit lines."""
    n = max(2, math.ceil((plan.tf_s - plan.t0_s) / plan_step_s) + 1)
    t = np.linspace(plan.t0_s, plan.tf_s, n)
    p = plan.evaluate(t, 0)
    return FlightDescription(
        vehicle_id=vehicle_id,
        mission=mission,
        rate_hz=float(rate_hz),
        waypoints_W=tuple(tuple(float(c) for c in w) for w in waypoints_W),
        waypoint_times_s=tuple(float(x) for x in waypoint_times_s),
        plan_t_s=tuple(float(x) for x in t),
        plan_p_W=tuple((float(r[0]), float(r[1]), float(r[2])) for r in p),
        eps_d=float(eps_d),
        eps_c=float(design.eps_c),
        U=tuple(float(u) for u in design.U),
        thrust_limit_m_s2=float(design.thrust_limit_m_s2),
        delta_g_m_s2=float(delta_g_m_s2),
        g=float(design.g),
        anchors_W=tuple(tuple(float(c) for c in a) for a in anchors_W),
        room_min_W=None if room is None else room[0],
        room_max_W=None if room is None else room[1],
    )


def flight_description_from_result(
    result: object,  # gcs.planning.PlanResult
    vehicle_id: str = "cf1",
    anchors_W: Sequence[Vec3] | None = None,
) -> FlightDescription:
    """flight_description() for a gcs.planning.PlanResult (mission, plan, design); the room of the mission."""
    m = result.mission
    anchors = tuple(anchors_W) if anchors_W is not None else m.room.anchors_W
    return flight_description(
        vehicle_id=vehicle_id, mission=m.name, plan=result.plan, design=result.design,
        waypoints_W=m.waypoints_W, waypoint_times_s=m.waypoint_times_s, eps_d=m.eps_d,
        delta_g_m_s2=m.delta_g_m_s2, rate_hz=m.rate_hz, anchors_W=anchors,
        room=room_box(anchors, m.vehicle.floor_z_m),
    )
