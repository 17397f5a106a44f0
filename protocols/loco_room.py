"""The Loco Positioning room both sides agree on by default: six anchors around a 4 x 4 x 3 m room.

The emulator ranges to these anchors (firmware_sim) and the ground station draws them (dashboards);
a mission can give its own (`room.anchors_m`), which the ground station passes to the emulator.
"""

from __future__ import annotations

Vec3 = tuple[float, float, float]

DEFAULT_ANCHORS_W: tuple[Vec3, ...] = (
    # Four near the floor in alternate corners and two near the ceiling: mixed heights keep z observable.
    (-2.0, -2.0, 0.1),
    (2.0, -2.0, 2.9),
    (2.0, 2.0, 0.1),
    (-2.0, 2.0, 2.9),
    (0.0, -2.0, 1.5),
    (0.0, 2.0, 1.5),
)  # m, world z-up
MIN_ANCHORS = 4  # TWR needs at least 4 (FW src/deck/drivers/src/Kconfig)
MAX_ANCHORS = 8  # at most 8 in TWR


def anchors_arg(anchors_W: tuple[Vec3, ...]) -> str:
    """The emulator's --anchors argument: 'x,y,z;x,y,z;...' (repr floats: exact round trip)."""
    return ";".join(",".join(repr(float(c)) for c in a) for a in anchors_W)


def parse_anchors_arg(text: str) -> tuple[Vec3, ...]:
    """Inverse of anchors_arg; ValueError naming the problem."""
    out = []
    for part in text.split(";"):
        vals = tuple(float(v) for v in part.split(","))
        if len(vals) != 3:
            raise ValueError(f"anchor {part!r} is not x,y,z")
        out.append((vals[0], vals[1], vals[2]))
    if not MIN_ANCHORS <= len(out) <= MAX_ANCHORS:
        raise ValueError(f"{len(out)} anchors: TWR needs {MIN_ANCHORS} to {MAX_ANCHORS}")
    return tuple(out)
