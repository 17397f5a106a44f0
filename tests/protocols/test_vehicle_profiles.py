"""The thrust16 meaning of each vehicle profile (protocols/vehicle_profiles.py), shared by both sides."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.thrust import THRUST16_MAX, ThrustCurve
from protocols.vehicle_profiles import PROFILES, UnknownProfileError, get_profile, profile_names


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(sorted(PROFILES)), c=st.integers(1, THRUST16_MAX - 1), mass=st.floats(0.02, 0.06))
def test_command_inverts_the_mapping_for_every_profile(name, c, mass):
    curve = get_profile(name).curve(mass)
    t = curve.normalized_thrust(c)
    assert curve.command(t) == pytest.approx(c, abs=1e-6)
    assert curve.thrust16(t) == (c, False)


def test_cf21plus_is_linear_and_paper_2017_is_foerster():
    plus, paper = get_profile("cf21plus").curve(), get_profile("paper-2017").curve()
    assert plus.motor_force(THRUST16_MAX) == 0.12
    assert plus.motor_force(THRUST16_MAX // 2) == pytest.approx(0.06, rel=1e-4)
    assert paper.motor_force(THRUST16_MAX) == pytest.approx(0.1597, abs=5e-5)
    assert paper == ThrustCurve()  # the project's default curve is the paper's vehicle
    assert plus.thrust16(100.0) == (THRUST16_MAX, True)  # more than the motors give: clamped and said so


def test_unknown_profile_names_the_choices():
    with pytest.raises(UnknownProfileError, match="cf21plus, paper-2017"):
        get_profile("cf3")
    assert profile_names() == ("cf21plus", "paper-2017")


def test_full_force_must_be_positive():
    with pytest.raises(ValueError, match="full_force_n"):
        ThrustCurve(0.03, full_force_n=0.0)
