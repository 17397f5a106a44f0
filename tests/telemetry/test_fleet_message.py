"""The fleet description on the bus (protocols/bus.py, docs/telemetry.md) and the fleet dashboard's
separation join (gcs/dashboard/fleet_series.py): round trips, malformed payloads, random arrival orders."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.dashboard.fleet_series import SeparationJoin, certified_bounds, fleet_pairs, scaled_distance
from protocols import bus

FLEET = bus.FleetDescription(
    fleet="fleet-4 (paper room)", vehicle_ids=("cf1", "cf2", "cf3"), separation_m=(0.12, 0.12, 0.3),
    pairs=(bus.FleetPair("cf1", "cf3", 1.25, 0.21, 2.0, 2.5), bus.FleetPair("cf2", "cf1", None, None)),
    on_vehicle_fault="hold",
)


def test_fleet_round_trip_schema_and_key():
    payload = bus.encode_fleet(FLEET)
    d = json.loads(payload)
    assert (d["schema"], d["version"]) == ("flatgcs.fleet", bus.SCHEMA_VERSION)
    assert d["pairs"][1]["certified_min_scaled"] is None  # not known: null, never 0
    assert bus.decode_fleet(payload) == FLEET
    key = bus.key(bus.fleet_key_chunk(FLEET.fleet), "fleet")
    assert key == "flatgcs/v1/fleet-4__paper_room_/fleet"
    assert bus.parse_key(key) == ("fleet-4__paper_room_", "fleet")
    assert bus.decode("fleet", payload) == FLEET
    # the dashboard's pairs: every pair in fleet order, the certified bound wherever the plan gave one
    assert fleet_pairs(FLEET) == [("cf1", "cf2"), ("cf1", "cf3"), ("cf2", "cf3")]
    assert certified_bounds(FLEET) == {("cf1", "cf2"): None, ("cf1", "cf3"): 1.25, ("cf2", "cf3"): None}


@given(st.text(max_size=80))
def test_any_fleet_name_gives_a_valid_key_chunk(name):
    chunk = bus.fleet_key_chunk(name)
    assert bus.VEHICLE_ID_RE.match(chunk)
    assert bus.parse_key(bus.key(chunk, "fleet"))[0] == chunk


@pytest.mark.parametrize(("field", "value", "match"), [
    ("vehicle_ids", [], "vehicle_ids"),
    ("vehicle_ids", ["cf1", "cf1"], "twice"),
    ("vehicle_ids", ["a/b"], "vehicle_ids"),
    ("separation_m", [0.1, 0.1], "separation_m"),
    ("separation_m", [0.1, 0.0, 0.3], "separation_m"),
    ("pairs", [{"a": "cf1", "b": "zz"}], "pair"),
    ("pairs", [{"a": "cf1", "b": "cf1"}], "pair"),
    ("pairs", [{"a": "cf1", "b": "cf2", "certified_min_scaled": "1"}], "certified_min_scaled"),
    ("pairs", {"a": "cf1"}, "pairs"),
    ("version", 1, "version"),
])
def test_malformed_fleet_payloads_are_refused_with_the_field(field, value, match):
    d = json.loads(bus.encode_fleet(FLEET))
    d[field] = value
    with pytest.raises(bus.BusDecodeError, match=match):
        bus.decode_fleet(json.dumps(d).encode())


_json = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                     lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3), c, max_size=3),
                     max_leaves=8)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(["fleet", "vehicle_ids", "separation_m", "pairs", "on_vehicle_fault"]), _json, st.booleans())
def test_a_fleet_payload_with_any_field_replaced_decodes_or_raises_bus_decode_error(field, value, drop):
    d = json.loads(bus.encode_fleet(FLEET))
    if drop:
        d.pop(field)
    else:
        d[field] = value
    message = None
    try:
        got = bus.decode_fleet(json.dumps(d).encode())
    except bus.BusDecodeError as exc:  # any other exception fails the test: a dashboard must never crash
        message = str(exc)
    else:
        assert isinstance(got, bus.FleetDescription)
    assert message is None or message


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 4), st.integers(1, 60))
def test_separation_join_gives_every_common_instant_once_whatever_the_arrival_order(seed, n_vehicles, n_ticks):
    rng = np.random.default_rng(seed)
    ids = [f"v{i}" for i in range(n_vehicles)]
    r = (0.12, 0.12, 0.3)
    ticks = []  # (vid, t_s, p_W, phase); some ticks missing, some not flown
    for vid in ids:
        for k in range(n_ticks):
            if rng.random() < 0.8:
                phase = "unlock" if k < 2 else "track"
                ticks.append((vid, -0.02 + 0.01 * k, tuple(rng.uniform(-1, 1, 3)), phase))
    order = rng.permutation(len(ticks))
    pairs = [(a, b) for i, a in enumerate(ids) for b in ids[i + 1:]]
    join = SeparationJoin(pairs, r)
    got = {}
    for i in order:
        for pair, t_s, s in join.add(*ticks[i]):
            key = (pair, round(t_s * 1000))
            assert key not in got  # once per pair and instant
            got[key] = s
    by = {(vid, round(t * 1000)): p for vid, t, p, ph in ticks if ph == "track"}
    want = {}
    for a, b in pairs:
        for (vid, k), p in by.items():
            if vid == a and (b, k) in by:
                want[((a, b), k)] = math.dist((0, 0, 0), np.subtract(by[(b, k)], p) / np.array(r))
    assert got.keys() == want.keys()
    for key, s in got.items():
        assert s == pytest.approx(want[key], rel=1e-12)
        assert s == pytest.approx(scaled_distance(by[(key[0][0], key[1])], by[(key[0][1], key[1])], r), rel=1e-12)
