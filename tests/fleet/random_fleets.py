"""A generator of random fleets for the fleet planner's property test and benchmark (fixed seeds).

Vehicles start on a ring around the middle of the paper's room (x, y in [0, 2] m, heights 0.2-0.8 m), at
least 0.45 m apart, and fly to the start of another vehicle (a random permutation, so paths cross), through
a random middle waypoint near the room's centre, at shared times [0, t1, T]. Shared limits: the paper's
delta_g and T_limit, eps_d in [6, 12] deg, 12 control points.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gcs.mission.fleet import Fleet, FleetSettings, FleetVehicle, load_fleet
from gcs.mission.model import Mission, SplineSettings

CENTRE_M = (1.0, 1.0, 0.5)


def base_fleet() -> Fleet:
    return load_fleet("missions/fleet-4.yaml")


def random_fleet(base: Fleet, rng: np.random.Generator, n: int, index: int = 0, n_ctrl: int = 12,
                 duration_s: float | None = None, middle: bool = True) -> Fleet:
    """middle=False: start -> goal only (rest to rest), the benchmark's 8 and 16 vehicle fleets."""
    template: Mission = base.vehicles[0].mission
    ring = max(0.9, 0.45 * n / (2 * math.pi) * 1.2)
    phase = rng.uniform(0, 2 * math.pi)
    angles = phase + 2 * math.pi * np.arange(n) / n
    z = rng.uniform(0.2, 0.8, n)
    starts = np.stack([CENTRE_M[0] + ring * np.cos(angles), CENTRE_M[1] + ring * np.sin(angles), z], axis=1)
    goals = starts[rng.permutation(n)]
    goals[:, 2] = rng.uniform(0.2, 0.8, n)
    mids = np.array(CENTRE_M) + rng.uniform(-0.5, 0.5, (n, 3)) * np.array([ring, ring, 0.6])
    T = duration_s if duration_s is not None else float(rng.uniform(9.0, 14.0))
    t1 = float(rng.uniform(0.35, 0.65)) * T
    eps_d = math.radians(float(rng.uniform(6.0, 12.0)))
    vehicles = []
    for i in range(n):
        points = (starts[i], mids[i], goals[i]) if middle else (starts[i], goals[i])
        wps = tuple(tuple(float(v) for v in p) for p in points)
        m = replace(template, name=f"random-{index}/v{i}", source=f"<random fleet {index}, v{i}>", waypoints_W=wps,
                    waypoint_times_s=(0.0, t1, T) if middle else (0.0, T), eps_d=eps_d, eps_c=None,
                    spline=SplineSettings(n_control_points=n_ctrl))
        vehicles.append(FleetVehicle(id=f"v{i}", system_id=i + 1, mission=m))
    return Fleet(name=f"random-{index}", vehicles=tuple(vehicles), settings=FleetSettings(), source=f"<random {index}>")
