"""The fleet-mission loader: fleet-4.yaml loads to full per-vehicle Missions; every invalid fleet file gives one
MissionError line naming the file, the line, the dotted key (with the vehicle's index) and the value."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from gcs.errors import MissionError
from gcs.mission import load_mission
from gcs.mission.fleet import is_fleet_file, load_fleet, parse_fleet

ROOT = Path(__file__).resolve().parents[2]
FLEET4 = ROOT / "missions" / "fleet-4.yaml"
TEXT = FLEET4.read_text(encoding="utf-8")
MESSAGE = re.compile(r"^(?P<file>[^\n]+?):(?P<line>\d+): (?P<key>[^=\n]+?) = (?P<value>[^\n]*?): [^\n;]+; [^\n]+$")


def line_of(text: str, fragment: str) -> int:
    """1-based line of the one line containing fragment; `fragment#2` means the second of two such lines."""
    fragment, _, nth = fragment.partition("#")
    hits = [i + 1 for i, line in enumerate(text.splitlines()) if fragment in line]
    assert len(hits) == (int(nth) if nth else 1), f"{fragment!r} is on lines {hits}"
    return hits[-1]


def fails(text: str) -> re.Match:
    with pytest.raises(MissionError) as e:
        parse_fleet(text, "f.yaml")
    msg = str(e.value)
    m = MESSAGE.match(msg)
    assert m is not None, msg
    return m


def test_fleet4_loads_to_four_full_missions_with_the_shared_settings():
    fleet = load_fleet(FLEET4)
    paper = load_mission(ROOT / "missions" / "paper.yaml")
    assert fleet.ids == ("cf1", "cf2", "cf3", "cf4")
    assert [v.system_id for v in fleet.vehicles] == [1, 2, 3, 4]
    assert fleet.settings.separation_m == (0.12, 0.12, 0.3)
    assert fleet.settings.separation_refine == 4
    cf1 = fleet.vehicles[0].mission
    # the paper's values, shared by every vehicle; cf1 flies the paper's waypoints
    for field in ("waypoints_W", "waypoint_times_s", "eps_d", "delta_g_m_s2", "thrust_limit_m_s2", "gains", "eps_c",
                  "boundary", "spline", "rate_hz", "hover_s", "yaw_rate_r", "vehicle", "room", "g"):
        assert getattr(cf1, field) == getattr(paper, field), field
    assert math.degrees(fleet.vehicles[3].mission.eps_d) == pytest.approx(5.0)
    assert fleet.vehicles[2].mission.waypoint_times_s == (0.0, 7.5, 15.0)
    assert all(v.mission.link.url == "sitl" for v in fleet.vehicles)
    assert "vehicles[1], id cf2" in fleet.vehicles[1].mission.source
    assert is_fleet_file(FLEET4)
    assert not is_fleet_file(ROOT / "missions" / "paper.yaml")


@pytest.mark.parametrize(
    ("old", "new", "key", "fragment"),
    [
        ("  - id: cf2 ", "  - id: cf1 ", "vehicles[1].id", "  - id: cf1 #2"),
        ("    system_id: 3", "    system_id: 2", "vehicles[2].system_id", "    system_id: 2#2"),
        ("times_s: [0, 7.5, 15]\n  - id: cf4", "times_s: [0, 7.5, 14]\n  - id: cf4", "vehicles[2].waypoints.times_s",
         "      positions_m: [[-0.5, 1, 0.5]"),
        ("times_s: [0, 5, 10, 15]\n  - id: cf2", "times_s: [0, 5, 4, 15]\n  - id: cf2",
         "vehicles[0].waypoints.times_s[2]", "times_s: [0, 5, 4, 15]"),
        ("separation_m: [0.12, 0.12, 0.3]", "separation_m: [0.12, 0, 0.3]", "fleet.separation_m", "separation_m:"),
        ("    system_id: 4", "    system_id: 4\n    colour: red", "vehicles[3].colour", "colour: red"),
        ("    system_id: 4", "    system_id: 256", "vehicles[3].system_id", "system_id: 256"),
        ("[2.5, 0.7, 0.3], [1, 0.7, 0.6]", "[2.5, 0.7, -1.3], [1, 0.7, 0.6]", "vehicles[3].vehicle.floor_z_m",
         "  floor_z_m: -1.0"),
    ],
)
def test_an_invalid_fleet_names_the_vehicle_key_and_line(old, new, key, fragment):
    assert old in TEXT
    text = TEXT.replace(old, new, 1)
    m = fails(text)
    assert m["file"] == "f.yaml"
    assert m["key"] == key
    assert int(m["line"]) == line_of(text, fragment)


def test_a_vehicles_own_vehicle_keys_override_the_shared_ones():
    text = TEXT.replace("    system_id: 4\n", "    system_id: 4\n    vehicle: {start: floor, floor_z_m: 0.0}\n", 1)
    fleet = parse_fleet(text, "f.yaml")
    own, shared = fleet.vehicles[3].mission.vehicle, fleet.vehicles[0].mission.vehicle
    assert (own.start, own.floor_z_m, own.mass_kg) == ("floor", 0.0, shared.mass_kg)
    assert (shared.start, shared.floor_z_m) == ("airborne", -1.0)


def test_links_and_crazyradio_dongles_are_per_vehicle():
    text = TEXT.replace("    system_id: 1\n", "    system_id: 1\n    link: {url: 'udp://127.0.0.1:14570', "
                        "crazyradio: 'radio://0'}\n", 1)
    fleet = parse_fleet(text, "f.yaml")
    assert fleet.vehicles[0].mission.link.url == "udp://127.0.0.1:14570"
    assert fleet.vehicles[0].crazyradio == "radio://0"
    assert fleet.vehicles[1].crazyradio is None
    m = fails(text.replace("crazyradio: 'radio://0'", "crazyradio: 'usb://0'"))
    assert m["key"] == "vehicles[0].link.crazyradio"


def test_docs_fleet_table_lists_exactly_the_fleet_keys():
    from gcs.mission import fleet, loader

    doc = (ROOT / "docs" / "mission-file.md").read_text(encoding="utf-8").split("\n## Fleet missions")[1]
    documented = set(re.findall(r"^\| `([^`]+)`", doc, flags=re.MULTILINE))
    expected = {f"fleet.{k}" for k in fleet.FLEET_KEYS} | {"vehicles"}
    expected |= {f"vehicles[i].{k}" for k in fleet.VEHICLE_ENTRY_KEYS}
    assert documented == expected
    assert set(fleet.FLEET_TOP_KEYS) - {"fleet", "vehicles"} < set(loader.TOP_KEYS)  # the shared sections


DOC_FLEET_EDITS = [  # the one edit of fleet-4.yaml behind each example in the fleet section, in order
    ("  - id: cf2 ", "  - id: cf1 "),
    ("    system_id: 3", "    system_id: 2"),
    ("times_s: [0, 5, 10, 15]\n  - id: cf2", "times_s: [0, 5, 4, 15]\n  - id: cf2"),
    ("times_s: [0, 7.5, 15]\n  - id: cf4", "times_s: [0, 7.5, 14]\n  - id: cf4"),
    ("separation_m: [0.12, 0.12, 0.3]", "separation_m: [0.12, 0, 0.3]"),
]


def test_docs_fleet_error_examples_are_what_the_loader_says():
    doc = (ROOT / "docs" / "mission-file.md").read_text(encoding="utf-8")
    examples = [line for line in doc.splitlines() if line.startswith("fleet.yaml:")]
    produced = []
    for old, new in DOC_FLEET_EDITS:
        with pytest.raises(MissionError) as info:
            parse_fleet(TEXT.replace(old, new, 1), "fleet.yaml")
        produced.append(str(info.value))
    assert examples == produced
