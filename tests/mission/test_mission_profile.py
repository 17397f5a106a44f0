"""vehicle.profile in a mission: its mass and T_limit follow the profile unless given; too much T_limit is refused."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gcs.errors import MissionError
from gcs.mission.loader import parse_mission
from protocols.thrust import THRUST16_MAX

PAPER_TEXT = (Path(__file__).resolve().parents[2] / "missions" / "paper.yaml").read_text(encoding="utf-8")
MASS_LINE = ("  mass_kg: 0.03166              # project default: reproduces T_limit = 20.18 m/s^2 with the Foerster"
             " curve\n")
TLIM_LINE = "  thrust_limit_m_s2: 20.18      # section 2, eq. (4): T_limit = 20.18 m/s^2\n"


def _cf21plus(t_limit: str | None = None, mass: str | None = None) -> str:
    text = PAPER_TEXT.replace(MASS_LINE, "  profile: cf21plus\n" + (f"  mass_kg: {mass}\n" if mass else ""))
    return text.replace(TLIM_LINE, f"  thrust_limit_m_s2: {t_limit}\n" if t_limit else "")


def test_paper_mission_assumes_the_paper_vehicle():
    m = parse_mission(PAPER_TEXT, "m.yaml")
    assert m.vehicle.profile == "paper-2017"
    assert m.thrust_limit_m_s2 == 20.18
    assert m.vehicle.thrust_curve().hover_thrust16 == 40621


def test_cf21plus_mass_and_t_limit_follow_the_profile():
    m = parse_mission(_cf21plus(), "m.yaml")
    assert m.vehicle.profile == "cf21plus"
    assert m.vehicle.mass_kg == 0.0318
    assert m.thrust_limit_m_s2 == pytest.approx(4 * 0.12 / 0.0318)  # 15.09 m/s^2
    curve = m.vehicle.thrust_curve()
    assert curve.normalized_thrust(THRUST16_MAX) == pytest.approx(m.thrust_limit_m_s2)
    assert curve.hover_thrust16 == 42592
    heavy = parse_mission(_cf21plus(mass="0.035"), "m.yaml")
    assert heavy.thrust_limit_m_s2 == pytest.approx(4 * 0.12 / 0.035)


def test_t_limit_above_what_the_motors_give_is_refused_before_planning():
    with pytest.raises(MissionError) as info:
        parse_mission(_cf21plus(t_limit="20.18"), "m.yaml")
    msg = str(info.value)
    assert "\n" not in msg
    assert "limits.thrust_limit_m_s2 = 20.18" in msg
    assert "15.09" in msg
    assert re.match(r"^m\.yaml:\d+: ", msg)
    assert parse_mission(_cf21plus(t_limit="15"), "m.yaml").thrust_limit_m_s2 == 15.0


def test_unknown_profile_names_the_choices():
    with pytest.raises(MissionError) as info:
        parse_mission(PAPER_TEXT.replace(MASS_LINE, "  profile: cf3\n"), "m.yaml")
    msg = str(info.value)
    assert "vehicle.profile = cf3" in msg
    assert "cf21plus" in msg
    assert "paper-2017" in msg
