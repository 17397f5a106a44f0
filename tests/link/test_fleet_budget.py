"""Shared links: vehicles per serial radio and per Crazyradio at a loop rate, and the refusal with what fits."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.link.budget import USABLE_FRACTION, flight_budget, frame_bytes
from gcs.link.fleet_budget import (
    BUDGET_RATES,
    CRAZYRADIO_PACKETS_S,
    SharedLink,
    crazyradio_vehicles,
    fleet_link_problems,
    serial_vehicles,
    shared_link_problem,
)
from gcs.mission.fleet import parse_fleet

FLEET4 = open("missions/fleet-4.yaml", encoding="utf-8").read()  # noqa: SIM115


def test_the_table_of_docs_radio_md():
    # unsigned, telemetry (ATTITUDE + LOCAL_POSITION_NED) at the loop rate
    assert [serial_vehicles(r, 57600) for r in (100, 50, 25)] == [0, 1, 2]
    assert [serial_vehicles(r, 115200) for r in (100, 50, 25)] == [1, 2, 4]
    assert [serial_vehicles(r, 57600, signing=True) for r in (100, 50, 25)] == [0, 0, 1]
    assert [serial_vehicles(r, 115200, signing=True) for r in (100, 50, 25)] == [0, 1, 3]
    assert [crazyradio_vehicles(r) for r in (100, 50, 25)] == [1, 3, 6]


def test_serial_count_is_the_single_budget_summed():
    """n vehicles fit iff n times one vehicle's bytes each way fit in the usable capacity; n + 1 do not."""
    for baud in (57600, 115200, 230400):
        for rate in (100, 50, 25):
            n = serial_vehicles(rate, baud)
            one = flight_budget(rate, rate, False, baud, {"ATTITUDE": rate, "LOCAL_POSITION_NED": rate})
            usable = USABLE_FRACTION * baud / 10
            assert n * max(one.up_bytes_s, one.down_bytes_s) <= usable
            assert (n + 1) * max(one.up_bytes_s, one.down_bytes_s) > usable
    # 25 Hz down: 25 * (40 + 40) + HEARTBEAT + 2 SYS_STATUS + TIMESYNC = 2146 B/s; two fit in 4608, three do not
    assert 25 * (frame_bytes("ATTITUDE") + frame_bytes("LOCAL_POSITION_NED")) + 21 + 2 * 52 + 21 == 2146


def test_crazyradio_count_is_exchanges_within_the_dongle():
    for rate in (100, 50, 25, 10):
        n = crazyradio_vehicles(rate)
        per = max(rate + 10, 2 * rate + 10)
        assert n * per <= USABLE_FRACTION * CRAZYRADIO_PACKETS_S < (n + 1) * per


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(2, 12), st.sampled_from((100.0, 50.0, 25.0)), st.sampled_from((57600, 115200, None)))
def test_a_refusal_says_what_would_fit_and_that_is_true(n, rate, baud):
    link = SharedLink(where="X", vehicle_ids=tuple(f"v{i}" for i in range(n)), rate_hz=rate, baud=baud)
    count = crazyradio_vehicles if baud is None else (lambda r: serial_vehicles(r, baud))
    problem = shared_link_problem(link)
    if n <= count(rate):
        assert problem is None
        return
    assert problem is not None
    assert "\n" not in problem
    assert f"it carries {count(rate)} at {rate:g} Hz" in problem
    slower = [r for r in BUDGET_RATES if r < rate and count(r) >= n]
    if slower:
        assert f"tracker.rate_hz <= {slower[0]:g}" in problem
        assert count(slower[0]) >= n  # the suggestion carries them all
    else:
        assert "no listed rate carries them all" in problem


def with_links(urls: list[str], radios: list[str | None] | None = None) -> str:
    text = FLEET4
    for i, url in enumerate(urls):
        extra = f", crazyradio: '{radios[i]}'" if radios and radios[i] else ""
        text = text.replace(f"    system_id: {i + 1}\n", f"    system_id: {i + 1}\n    link: {{url: '{url}'{extra}}}\n")
    return text


def test_a_fleet_sharing_one_radio_is_refused_with_what_would_fit():
    serial = "serial:///dev/ttyUSB0?baud=115200"
    fleet = parse_fleet(with_links([serial] * 4), "f.yaml")
    (problem,) = fleet_link_problems(fleet)
    assert problem.startswith("link budget: 4 vehicles (cf1, cf2, cf3, cf4) at 100 Hz do not fit on the serial "
                              "radio /dev/ttyUSB0 at 115200 baud: it carries 1 at 100 Hz")
    assert "tracker.rate_hz <= 25" in problem
    # on two radios of their own, two each at 100 Hz still do not fit; at 25 Hz (4 per 115200 radio) they would
    two = parse_fleet(with_links([serial, serial, "serial:///dev/ttyUSB1?baud=115200"] * 1 + [
        "serial:///dev/ttyUSB1?baud=115200"]), "f.yaml")
    assert len(fleet_link_problems(two)) == 2
    slow = parse_fleet(with_links([serial] * 4).replace("rate_hz: 100", "rate_hz: 25"), "f.yaml")
    assert fleet_link_problems(slow) == []
    # UDP links (the emulators, one each) are not shared radios
    assert fleet_link_problems(parse_fleet(FLEET4, "f.yaml")) == []


def test_vehicles_behind_one_crazyradio_dongle_share_it():
    urls = [f"udp://127.0.0.1:{14570 + i}" for i in range(4)]
    fleet = parse_fleet(with_links(urls, ["radio://0", "radio://0", "radio://1", "radio://1"]), "f.yaml")
    problems = fleet_link_problems(fleet)
    assert len(problems) == 2
    assert all("Crazyradio radio://" in p and "it carries 1 at 100 Hz" in p for p in problems)
    assert all("tracker.rate_hz <= 50" in p for p in problems)  # 2 per dongle fit at 50 Hz (3 do)
    fifty = parse_fleet(with_links(urls, ["radio://0"] * 4).replace("rate_hz: 100", "rate_hz: 50"), "f.yaml")
    (p,) = fleet_link_problems(fifty)
    assert "it carries 3 at 50 Hz; fly all 4 at tracker.rate_hz <= 40, or split them over 2 links" in p


@pytest.mark.parametrize("rate", [100.0, 50.0, 25.0])
def test_one_vehicle_on_a_link_is_never_a_shared_problem(rate):
    assert shared_link_problem(SharedLink(where="radio://0", vehicle_ids=("a",), rate_hz=rate)) is None
