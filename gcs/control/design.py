"""Bound design of section 4.2: existence conditions (52)-(53) and the choice of U by problem (51)."""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Design:
    """Everything the tracker needs besides the reference: the outcome of the bound design."""

    eps_c: float  # rad, angle-input limit (34)
    U: Vec3  # m/s^2, virtual-input bounds (39): U_x, U_y, U_z
    k1: Vec3  # K_q1 for q = x, y, z (40)
    k2: Vec3  # K_q2 for q = x, y, z (40)
    thrust_limit_m_s2: float  # T_limit (4), (33)
    g: float  # m/s^2
