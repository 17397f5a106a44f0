"""The coordination messages (round trips, malformed frames never raise anything but WireError), the
agreement rules between parts, and the joint-plan digest (same plan, same digest; any change, another)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.coordination import wire
from gcs.coordination.agreement import judge
from gcs.coordination.digest import plan_digest, plan_document
from gcs.coordination.tracks import decode_tracks
from gcs.coordination.wire import Hello, WireError
from tests.coordination.conftest import SHORT

FLEET = ("a1", "b2", "c3")


def hello(part: str, vehicles: tuple[str, ...], digest: str = "d" * 64, state: str = "agreeing",
          version: str = "0.1.0") -> Hello:
    return Hello(part=part, vehicles=vehicles, digest=digest, gcs_version=version, state=state)


def test_messages_round_trip_and_keys_are_per_fleet_and_part():
    h = Hello("a1-x", ("a1",), "ab" * 32, "0.1.0", "agreed", "host", 42)
    assert wire.decode_hello(wire.encode_hello(h)) == h
    rt = Hello("a1-x", ("a1",), "ab" * 32, "0.1.0", "agreed", "host", 42, mode="realtime")
    assert wire.decode_hello(wire.encode_hello(rt)) == rt
    old = json.loads(wire.encode_hello(h))
    del old["mode"]  # a hello of a gcs before real-time parts: lockstep
    assert wire.decode_hello(json.dumps(old).encode()).mode == "lockstep"
    c = wire.ClockState("a1-x", 7, 1.25, 0.51, True)
    assert wire.decode_clock(wire.encode_clock(c)) == c
    ended = wire.decode_clock(wire.encode_clock(wire.ClockState("a1-x", 8, math.inf, None, False)))
    assert ended.floor_s == math.inf
    assert not ended.active
    a = wire.Abort("user", None, "user", "stop", None)
    assert wire.decode_abort(wire.encode_abort(a)) == a
    assert wire.decode_start(wire.encode_start("a1-x", 1.7e9)) == ("a1-x", 1.7e9)
    assert wire.key("fleet-4", "hello", "a1-x") == "flatgcs/fleet/v1/fleet-4/hello/a1-x"
    assert wire.key("fleet-4", "abort") == "flatgcs/fleet/v1/fleet-4/abort"
    assert wire.key("fleet-4", "alive", "*") == "flatgcs/fleet/v1/fleet-4/alive/*"
    with pytest.raises(ValueError, match="fleet name"):
        wire.key("my fleet", "abort")
    with pytest.raises(ValueError, match="part id"):
        wire.key("f", "clock", "a/b")


@pytest.mark.parametrize("payload", [
    b"", b"\xff\xfe", b"[]", b"null", b'{"schema": "flatgcs-fleet", "version": 2, "kind": "hello"}',
    json.dumps({"schema": "flatgcs-fleet", "version": 1, "kind": "clock", "part": "p", "seq": True,
                "floor_s": 0.0, "ready_s": None, "active": True}).encode(),
    json.dumps({"schema": "flatgcs-fleet", "version": 1, "kind": "clock", "part": "p", "seq": 1,
                "floor_s": "0", "ready_s": None, "active": True}).encode(),
    b'{"schema": "flatgcs-fleet", "version": 1, "kind": "clock", "part": "p", "seq": 1, "floor_s": NaN}',
    json.dumps({"schema": "flatgcs-fleet", "version": 1, "kind": "hello", "part": "p", "vehicles": ["a b"],
                "digest": "x", "gcs_version": "1", "state": "agreed"}).encode(),
    json.dumps({"schema": "flatgcs-fleet", "version": 1, "kind": "hello", "part": "p", "vehicles": ["a1"],
                "digest": "x", "gcs_version": "1", "state": "bored"}).encode(),
    json.dumps({"schema": "flatgcs-fleet", "version": 1, "kind": "hello", "part": "p", "vehicles": ["a1"],
                "digest": "x", "gcs_version": "1", "state": "agreed", "mode": "warp"}).encode(),
])
def test_malformed_frames_are_wire_errors(payload):
    for decode in (wire.decode_hello, wire.decode_clock, wire.decode_abort, wire.decode_start, decode_tracks):
        with pytest.raises(WireError):
            decode(payload)


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.binary(max_size=300),
                 st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
                              lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=6),
                              max_leaves=20).map(lambda d: json.dumps(d).encode()),
                 st.dictionaries(st.sampled_from(["part", "seq", "floor_s", "ready_s", "active", "vehicles",
                                                  "digest", "state", "origin", "t_s", "message", "fault_kind"]),
                                 st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4)
                                 | st.lists(st.text(max_size=4), max_size=3))
                 .map(lambda d: json.dumps({"schema": "flatgcs-fleet", "version": 1, "kind": "clock", **d}).encode())))
def test_no_frame_raises_anything_but_a_wire_error(payload):
    for decode in (wire.decode_hello, wire.decode_clock, wire.decode_abort, wire.decode_start, decode_tracks):
        with contextlib.suppress(WireError):
            decode(payload)


def test_parts_covering_the_fleet_with_one_digest_agree_in_two_phases():
    own = hello("p1", ("a1",))
    others = {"p2": hello("p2", ("b2",)), "p3": hello("p3", ("c3",))}
    assert judge(own, {"p2": others["p2"]}, FLEET).status == "waiting"
    assert "c3" in judge(own, {"p2": others["p2"]}, FLEET).why
    assert judge(own, others, FLEET).status == "covered"  # the others have not said agreed yet
    agreed = {p: dataclasses.replace(h, state="agreed") for p, h in others.items()}
    assert judge(own, agreed, FLEET).status == "go"
    flying = {**agreed, "p3": dataclasses.replace(agreed["p3"], state="flying")}
    assert judge(dataclasses.replace(own, state="agreed"), flying, FLEET).status == "go"


def test_a_different_digest_an_overlap_or_a_fleet_in_flight_is_refused_with_what_differs():
    own = hello("p1", ("a1",))
    v = judge(own, {"p2": hello("p2", ("b2", "c3"), digest="e" * 64, version="0.2.0")}, FLEET)
    assert v.status == "refused"
    assert "eeeeeeeeeeee" in v.why
    assert "dddddddddddd" in v.why
    assert "gcs 0.2.0 there, 0.1.0 here" in v.why
    v = judge(own, {"p2": hello("p2", ("a1", "b2"))}, FLEET)
    assert v.status == "refused"
    assert "vehicle a1 is in two parts" in v.why
    v = judge(own, {"p2": hello("p2", ("b2", "c3"), state="flying")}, FLEET)
    assert v.status == "refused"
    assert "already fly" in v.why
    v = judge(own, {"p2": hello("p2", ("b2", "c3"), state="refused")}, FLEET)
    assert v.status == "refused"
    assert "p2" in v.why
    rt = Hello(part="p2", vehicles=("b2", "c3"), digest="d" * 64, gcs_version="0.1.0", state="agreed", mode="realtime")
    v = judge(own, {"p2": rt}, FLEET)
    assert v.status == "refused"
    assert "flies in realtime, this part in lockstep" in v.why
    assert "--realtime" in v.why


@pytest.fixture(scope="module")
def short_plan():
    from gcs.mission.fleet import load_fleet
    from gcs.planning.fleet import plan_fleet

    return plan_fleet(load_fleet(SHORT))


def test_the_digest_is_deterministic_and_covers_the_plan_the_certificate_and_the_software(short_plan, tmp_path):
    from gcs.mission.fleet import load_fleet
    from gcs.planning.fleet import plan_fleet

    d = plan_digest(short_plan, "0.1.0")
    assert len(d) == 64
    # the file re-read and re-planned (comments changed: the plan is the same): the same digest
    copy = tmp_path / "copy.yaml"
    copy.write_text("# another comment\n" + SHORT.read_text())
    assert plan_digest(plan_fleet(load_fleet(copy)), "0.1.0") == d
    assert plan_digest(short_plan, "0.1.1") != d  # another gcs version
    moved = tmp_path / "moved.yaml"
    moved.write_text(SHORT.read_text().replace("[0.3, 0.5, 0.25]", "[0.3, 0.5, 0.2501]"))
    assert plan_digest(plan_fleet(load_fleet(moved)), "0.1.0") != d  # a waypoint 0.1 mm away
    policy = tmp_path / "policy.yaml"
    policy.write_text(SHORT.read_text().replace("on_vehicle_fault: land_all", "on_vehicle_fault: hold"))
    assert plan_digest(plan_fleet(load_fleet(policy)), "0.1.0") != d  # the fault policy is agreed too
    doc = plan_document(short_plan, "0.1.0")
    assert [v["id"] for v in doc["vehicles"]] == ["a1", "b2"]
    assert len(doc["vehicles"][0]["control_points_m"]) == 12
    assert doc["pairs"][0]["certified_min_scaled"] >= 1.0 - 1e-6
