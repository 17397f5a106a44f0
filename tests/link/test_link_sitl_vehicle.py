"""The sitl URL's vehicle profile and physics options reach the emulator's command line, and a real emulator."""

from __future__ import annotations

import pytest

from gcs.errors import LinkError
from gcs.link.sitl import SitlOptions, SitlProcess
from gcs.link.url import parse_link_url


def test_vehicle_and_physics_options_become_firmware_sim_flags():
    spec = parse_link_url("sitl?vehicle=cf21plus&battery_compensation=off&mass_step=5,0.003&force=0.001,0,0"
                          "&gust=0,0.002,0&gust_period=3&battery_charge=0.4")
    argv = SitlOptions().with_url_options(spec.options, spec.url).argv()
    joined = " ".join(argv)
    for flag in ("--vehicle cf21plus", "--battery-compensation off", "--mass-step 5,0.003", "--force 0.001,0,0",
                 "--gust 0,0.002,0", "--gust-period 3", "--battery-charge 0.4"):
        assert flag in joined
    # the URL's vehicle overrides the one the program set (the mission's)
    assert "--vehicle cf21plus" in " ".join(SitlOptions(vehicle="paper-2017").with_url_options(
        spec.options, spec.url).argv())


def test_unknown_vehicle_and_option_are_refused_in_one_line():
    with pytest.raises(LinkError, match=r"cf3.*cf21plus"):
        SitlOptions().with_url_options(parse_link_url("sitl?vehicle=cf3").options)
    with pytest.raises(LinkError, match="unknown option 'payload'"):
        parse_link_url("sitl?payload=3")


def test_a_bad_physics_value_comes_back_from_the_emulator_as_one_line():
    with pytest.raises(LinkError) as info:
        SitlProcess(SitlOptions().with_url_options(parse_link_url("sitl?mass_step=soon").options))
    msg = str(info.value)
    assert "\n" not in msg
    assert "--mass-step" in msg
    assert "exited with code 2" in msg
