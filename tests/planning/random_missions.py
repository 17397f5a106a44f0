"""A generator of random missions for the planner's property test and benchmark (fixed seeds).

Not the issue's generator: 3-6 waypoints anywhere in a 3 x 3 x 2 m box, segment durations drawn
log-uniformly in [1.2, 9] s (not round numbers, so end times like 17.38400000001 s occur), eps_d in
[3, 12] deg, delta_g/g in [0.02, 0.16], eps_c derived, the paper's spline (degree 5, 20 control points,
refine 4) and T_limit = 20.18 m/s^2. About half of them cannot be flown within their limits.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gcs.mission import load_mission
from gcs.mission.model import Mission

BOX_M = (3.0, 3.0, 2.0)


def base_mission() -> Mission:
    return load_mission("missions/paper.yaml")


def random_mission(base: Mission, rng: np.random.Generator, index: int = 0) -> Mission:
    n_wp = int(rng.integers(3, 7))
    positions = rng.uniform(0.0, 1.0, (n_wp, 3)) * np.array(BOX_M)
    durations = np.exp(rng.uniform(math.log(1.2), math.log(9.0), n_wp - 1))
    times = np.concatenate([[0.0], np.cumsum(durations)])
    eps_d = math.radians(float(rng.uniform(3.0, 12.0)))
    dg = float(rng.uniform(0.02, 0.16)) * base.g
    return replace(
        base,
        name=f"random-{index}",
        source=f"<random mission {index}>",
        waypoints_W=tuple(tuple(float(v) for v in p) for p in positions),
        waypoint_times_s=tuple(float(t) for t in times),
        eps_d=eps_d,
        delta_g_m_s2=dg,
        eps_c=None,
    )
