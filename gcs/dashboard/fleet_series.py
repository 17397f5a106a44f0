"""The fleet dashboard's own series: entity paths, one colour per vehicle, the pairs' scaled separation.

Pure (no rerun import), shared by the live fleet recording and the replay of a fleet folder.

The separation plot shows, per pair (a, b) of the fleet, s_ab(t) = ||(p_b(t) - p_a(t)) / r|| (component-wise
division by the separation radii r, the ellipsoid the joint plan certifies: separated when s_ab >= 1),
from the two vehicles' estimated positions at the same flight time (the vehicles share one start, so a
common flight time is one instant), for every tick both vehicles flew (the unlock and motors-off ticks,
before and after the flight, are left out, as in FLIGHT/fleet.json's measured separation).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence

from gcs.dashboard.series import PRE_FLIGHT_PHASES
from protocols.bus import FleetDescription

FLEET_ROOT = "fleet"
SEPARATION_ROOT = f"{FLEET_ROOT}/separation"
ELLIPSOID_PATH = f"{SEPARATION_ROOT}/ellipsoid"  # the line 1.0: on the separation ellipsoid
SEPARATION_EVENTS = f"{FLEET_ROOT}/events/separation"  # + /<a>-<b>: the status log's closest approach per pair
NOT_FLOWN = frozenset(PRE_FLIGHT_PHASES) | {"motors_off"}  # ticks where the vehicle is not flying
TIME_KEY_S = 1e-3  # ticks of two vehicles are at the same instant when their flight times agree to the ms

# distinct from each other and from the scene's own colours (anchors orange, room and limit lines grey,
# the emulator's truth green); a fleet larger than the palette cycles it
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (214, 39, 40), (148, 103, 189), (23, 190, 207), (140, 86, 75), (227, 119, 194),
    (188, 189, 34), (0, 0, 128), (128, 0, 0), (0, 128, 128), (255, 215, 0), (128, 128, 0),
    (255, 105, 180), (70, 130, 180), (160, 82, 45), (75, 0, 130),
)


def vehicle_color(index: int) -> tuple[int, int, int]:
    """The colour of the fleet's index-th vehicle (the order of the fleet file)."""
    return PALETTE[index % len(PALETTE)]


def pair_name(a: str, b: str) -> str:
    return f"{a}-{b}"


def separation_path(a: str, b: str) -> str:
    """Entity of one pair's scaled separation and its certified bound."""
    return f"{SEPARATION_ROOT}/{pair_name(a, b)}"


def fleet_events_path(vehicle_id: str) -> str:
    """Entity of one vehicle's lines in the fleet's status log."""
    return f"{FLEET_ROOT}/events/{vehicle_id}"


def scaled_distance(p_a: Sequence[float], p_b: Sequence[float], r: Sequence[float]) -> float:
    """||(p_b - p_a) / r||: below 1 inside the separation ellipsoid of radii r (m)."""
    return math.sqrt(sum(((b - a) / ri) ** 2 for a, b, ri in zip(p_a, p_b, r, strict=True)))


def fleet_pairs(fleet: FleetDescription) -> list[tuple[str, str]]:
    """Every pair of the fleet in its vehicles' order (a before b in the fleet file)."""
    ids = list(fleet.vehicle_ids)
    return [(a, b) for i, a in enumerate(ids) for b in ids[i + 1:]]


def certified_bounds(fleet: FleetDescription) -> dict[tuple[str, str], float | None]:
    """Per pair (fleet order) the plan's certified minimum of the scaled separation (None: not known)."""
    out: dict[tuple[str, str], float | None] = dict.fromkeys(fleet_pairs(fleet))
    for p in fleet.pairs:
        key = (p.a, p.b) if (p.a, p.b) in out else (p.b, p.a)
        if key in out:
            out[key] = p.certified_min_scaled
    return out


class SeparationJoin:
    """Joins the vehicles' ticks on their flight time and yields every pair's scaled separation once,
    as soon as both vehicles' positions at that instant are in. Keeps the last ``keep`` ticks of each
    vehicle (live ticks of a lockstep fleet arrive within a few ticks of each other)."""

    def __init__(self, pairs: Iterable[tuple[str, str]], r: Sequence[float], keep: int = 4000) -> None:
        self.pairs = list(pairs)
        self.r = tuple(float(x) for x in r)
        self._partners: dict[str, list[tuple[str, str]]] = {}
        for a, b in self.pairs:
            self._partners.setdefault(a, []).append((a, b))
            self._partners.setdefault(b, []).append((a, b))
        self._at: dict[str, dict[int, tuple[float, float, float]]] = {v: {} for v in self._partners}
        self._order: dict[str, deque[int]] = {v: deque() for v in self._partners}
        self._keep = keep

    def add(self, vid: str, t_s: float, p_W: Sequence[float], phase: str) -> list[tuple[tuple[str, str], float, float]]:
        """One tick of vehicle vid; returns [(pair, t_s, scaled)] for the pairs this tick completes."""
        if vid not in self._at or phase in NOT_FLOWN or not all(math.isfinite(x) for x in p_W):
            return []
        k = round(t_s / TIME_KEY_S)
        mine = self._at[vid]
        if k in mine:
            return []
        mine[k] = (float(p_W[0]), float(p_W[1]), float(p_W[2]))
        order = self._order[vid]
        order.append(k)
        if len(order) > self._keep:
            mine.pop(order.popleft(), None)
        out = []
        for a, b in self._partners[vid]:
            other = self._at[b if vid == a else a].get(k)
            if other is not None:
                pa, pb = (mine[k], other) if vid == a else (other, mine[k])
                out.append(((a, b), k * TIME_KEY_S, scaled_distance(pa, pb, self.r)))
        return out
