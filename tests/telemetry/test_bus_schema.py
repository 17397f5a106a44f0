"""protocols.bus: keys, the tick struct, the JSON messages, and garbage that must raise ValueError."""

from __future__ import annotations

import dataclasses
import json
import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.runtime.sample import FlightEvent, LinkSample, TickSample
from protocols import bus


def _tick(**kw) -> TickSample:
    base = {
        "tick": 123456, "t_s": -1.25, "vehicle_time_s": 3.5, "phase": "takeoff", "p_W": (0.1, -0.2, 0.3),
        "v_W": (1.0, 2.0, -3.0), "roll": 0.01, "pitch": -0.02, "yaw": 3.0, "p_ref_W": (0.5, 2.0, 1.0),
        "v_ref_W": (0.1, 0.2, 0.3), "a_ref_W": (-0.1, 0.5, 0.2), "eps_ref": 0.05, "roll_r": 0.06,
        "pitch_r": -0.07, "yaw_rate_r": 0.0, "thrust_m_s2": 9.9, "thrust16": 41234, "u": (0.3, -0.7, 2.5),
        "lam": (0.4, 0.3, 1.0), "saturated": (True, False, True), "fault": None, "jitter_s": 1.5e-4,
        "compute_s": 4.2e-5, "thrust16_clamped": True, "thrust_scale": 0.9375,
    }
    base.update(kw)
    return TickSample(**base)


def test_keys_and_parse():
    assert bus.key("cf1", "tick") == "flatgcs/v1/cf1/tick"
    assert bus.parse_key("flatgcs/v1/cf-2_b/flight") == ("cf-2_b", "flight")
    for bad in ("flatgcs/v2/cf1/tick", "flatgcs/v1/cf1/ticks", "flatgcs/v1/cf1", "x/flatgcs/v1/cf1/tick",
                "flatgcs/v1/c f/tick"):
        with pytest.raises(bus.BusDecodeError):
            bus.parse_key(bad)
    with pytest.raises(ValueError, match="vehicle id"):
        bus.key("cf/1", "tick")
    with pytest.raises(ValueError, match="kind"):
        bus.key("cf1", "state")


def test_tick_round_trip_every_field():
    s = _tick()
    payload = bus.encode_tick(s)
    assert len(payload) == bus.TICK_SIZE == 327
    assert payload[:4] == b"FG\x02\x01"
    m = bus.decode_tick(payload)
    for f in dataclasses.fields(TickSample):
        assert getattr(m, f.name) == getattr(s, f.name), f.name
    # the fault string and non-finite numbers survive too
    m2 = bus.decode_tick(bus.encode_tick(_tick(fault="reference_outside_design", jitter_s=math.inf,
                                               roll=math.nan, thrust16_clamped=False, saturated=(False,) * 3)))
    assert m2.fault == "reference_outside_design"
    assert m2.thrust_scale == 0.9375
    assert bus.decode_tick(bus.encode_tick(_tick(thrust_scale=None))).thrust_scale is None  # not estimated
    assert m2.jitter_s == math.inf
    assert math.isnan(m2.roll)
    assert m2.saturated == (False, False, False)
    assert not m2.thrust16_clamped


def test_tick_field_table_matches_the_documented_offsets():
    # docs/telemetry.md lists the offsets; they follow from TICK_FIELDS with no padding
    offsets, off = {}, 0
    for name, fmt in bus.TICK_FIELDS:
        offsets[name] = off
        off += struct.calcsize("<" + fmt)
    assert off == bus.TICK_SIZE
    got = (offsets["tick"], offsets["t_s"], offsets["p_W"], offsets["thrust16"], offsets["phase"])
    assert got == (4, 8, 24, 272, 275)
    raw = bus.encode_tick(_tick())
    assert struct.unpack_from("<d", raw, offsets["t_s"])[0] == -1.25
    assert struct.unpack_from("<H", raw, offsets["thrust16"])[0] == 41234


def test_tick_encode_rejects_what_does_not_fit():
    with pytest.raises(ValueError, match=r"thrust16|fit"):
        bus.encode_tick(_tick(thrust16=70000))
    with pytest.raises(ValueError, match="phase"):
        bus.encode_tick(_tick(phase="a-very-long-phase-name"))


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda b: b[:-1], "bytes"),
    (lambda b: b + b"\x00", "bytes"),
    (lambda b: b"XX" + b[2:], "magic"),
    (lambda b: b[:2] + b"\x01" + b[3:], "version 1"),  # the version before thrust_scale
    (lambda b: b[:2] + b"\x03" + b[3:], "version 3"),
    (lambda b: b[:3] + b"\x07" + b[4:], "schema id 7"),
    (lambda b: b[:274] + b"\xf0" + b[275:], "flags"),
    (lambda b: b[:275] + b"\xff\xfe" + b[277:], "UTF-8"),
    (lambda b: b"", "too short"),
])
def test_tick_decode_garbage_is_a_value_error(mutate, match):
    with pytest.raises(bus.BusDecodeError, match=match):
        bus.decode_tick(mutate(bus.encode_tick(_tick())))


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=400), st.sampled_from(bus.KINDS))
def test_random_bytes_never_crash_a_decoder(data, kind):
    try:
        bus.decode(kind, data)
    except bus.BusDecodeError as exc:  # any other exception (even another ValueError) fails the test
        message = str(exc)
    else:
        return
    assert message


@settings(max_examples=200, deadline=None)
@given(st.integers(0, bus.TICK_SIZE - 1), st.integers(0, 255))
def test_one_corrupted_byte_decodes_or_raises_value_error(pos, value):
    raw = bytearray(bus.encode_tick(_tick()))
    raw[pos] = value
    try:
        m = bus.decode_tick(bytes(raw))
    except bus.BusDecodeError:
        return
    assert isinstance(m, bus.TickMessage)


def test_event_link_round_trip_and_schema():
    e = FlightEvent(15.0, "phase", "hover")
    payload = bus.encode_event(e)
    d = json.loads(payload)
    assert (d["schema"], d["version"]) == ("flatgcs.event", 2)
    assert bus.decode_event(payload) == bus.EventMessage(15.0, "phase", "hover")
    ln = LinkSample(3.0, 900, 300, 2, 1, None, 0.25, True)
    m = bus.decode_link(bus.encode_link(ln))
    assert dataclasses.astuple(m) == dataclasses.astuple(ln)


def test_flight_round_trip(flight):
    f = flight.flight
    g = bus.decode_flight(bus.encode_flight(f))
    assert g == f
    assert len(g.plan_p_W) == len(g.plan_t_s) == 301  # 15 s at 0.05 s
    assert g.waypoints_W[1] == (0.5, 2.0, 1.0)
    assert len(g.anchors_W) == 6


@pytest.mark.parametrize(("kind", "payload", "match"), [
    ("event", b"\xff\x00", "UTF-8 JSON"),
    ("event", b"[1, 2]", "not an object"),
    ("event", b'{"schema": "flatgcs.link", "version": 1}', "schema"),
    ("event", b'{"schema": "flatgcs.event", "version": 3, "t_s": 0, "kind": "a", "message": "b"}', "version"),
    ("event", b'{"schema": "flatgcs.event", "version": 1, "t_s": 0, "kind": "a", "message": "b"}', "version"),
    ("event", b'{"schema": "flatgcs.event", "version": 2, "t_s": "x", "kind": "a", "message": "b"}', "t_s"),
    ("link", b'{"schema": "flatgcs.link", "version": 2, "t_s": 0, "frames_in": 1.5, "signing": true}', "frames_in"),
    ("flight", b'{"schema": "flatgcs.flight", "version": 2, "vehicle_id": "a/b"}', "vehicle"),
])
def test_json_garbage_is_a_value_error(kind, payload, match):
    with pytest.raises(bus.BusDecodeError, match=match):
        bus.decode(kind, payload)
