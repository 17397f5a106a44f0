"""Build the one-off flight description (protocols.bus.FlightDescription) from a plan and its design."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from gcs.control.design import Design
from protocols.bus import FlightDescription, Vec3

# The emulator's Loco room (docs/firmware_sim.md: 6 anchors around a 4 x 4 x 3 m room centred on
# the origin). gcs never imports firmware_sim; the loop passes the real anchors when it knows them.
DEFAULT_ANCHORS_W: tuple[Vec3, ...] = (
    (-2.0, -2.0, 0.1),
    (2.0, -2.0, 2.9),
    (2.0, 2.0, 0.1),
    (-2.0, 2.0, 2.9),
    (0.0, -2.0, 1.5),
    (0.0, 2.0, 1.5),
)
DEFAULT_ROOM_MIN_W: Vec3 = (-2.0, -2.0, 0.0)
DEFAULT_ROOM_MAX_W: Vec3 = (2.0, 2.0, 3.0)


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
    anchors_W: Sequence[Vec3] = DEFAULT_ANCHORS_W,
) -> FlightDescription:
    """flight_description() for a gcs.planning.PlanResult (mission, plan, design)."""
    m = result.mission
    return flight_description(
        vehicle_id=vehicle_id, mission=m.name, plan=result.plan, design=result.design,
        waypoints_W=m.waypoints_W, waypoint_times_s=m.waypoint_times_s, eps_d=m.eps_d,
        delta_g_m_s2=m.delta_g_m_s2, rate_hz=m.rate_hz, anchors_W=anchors_W,
    )
