"""What MavlinkLink sends: MAVLink 2 frames, our ids, sequence numbers, setpoint fields, the 1 Hz service."""

from __future__ import annotations

import pytest
from link_helpers import MemoryTransport

from gcs.errors import LinkError
from gcs.link.mavlink_link import MavlinkLink
from protocols.mavlink_dialect import mavlink, new_codec
from protocols.setpoint import decode_attitude_target, encode_attitude_target


class FakeMonotonic:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _decode(frames: list[bytes]) -> list:
    rx = new_codec(1, 1)
    out = []
    for f in frames:
        out += rx.parse_buffer(f) or []
    return out


def test_setpoint_frames_carry_the_fields_our_ids_and_increasing_sequence_numbers():
    t = MemoryTransport()
    link = MavlinkLink(t, None, clock=lambda: 1.7e9)
    with pytest.raises(LinkError, match="call wait_heartbeat"):
        link.send_attitude_target(encode_attitude_target(0, 0, 0, 0, 0), 0)
    link.vehicle = (1, 1)
    fields = encode_attitude_target(0.05, -0.1, 0.3, 0.2, 40621)
    for k in range(3):
        link.send_attitude_target(fields, 10 * k)
    with pytest.raises(ValueError, match="time_boot_ms"):
        link.send_attitude_target(fields, -1)
    msgs = _decode(t.sent)
    assert all(f[0] == 0xFD for f in t.sent)
    assert [m.get_seq() for m in msgs] == [0, 1, 2]
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in msgs} == {(255, 190)}
    m = msgs[-1]
    assert (m.time_boot_ms, m.target_system, m.target_component, m.type_mask) == (20, 1, 1, fields.type_mask)
    sp = decode_attitude_target(tuple(m.q), m.body_yaw_rate, m.thrust)  # float32 on the wire
    want = decode_attitude_target(fields.q_wxyz_ned, fields.body_yaw_rate_rad_s, fields.thrust01)
    assert (sp.roll_deg, sp.pitch_deg, sp.yaw_rate_deg_s) == pytest.approx(
        (want.roll_deg, want.pitch_deg, want.yaw_rate_deg_s), abs=1e-4)
    assert sp.thrust16 == want.thrust16 == 40621
    assert link.stats.frames_out == 3
    assert link.stats.types_out == {"SET_ATTITUDE_TARGET": 3}
    assert link.stats.bytes_out == sum(map(len, t.sent))


def test_the_link_never_sends_on_its_own_but_service_sends_heartbeat_and_timesync_when_due():
    t = MemoryTransport()
    mono = FakeMonotonic()
    link = MavlinkLink(t, None, clock=lambda: 1.7e9 + mono.t, monotonic=mono, timesync_period_s=2.0)
    link.vehicle = (1, 1)
    link.send_attitude_target(encode_attitude_target(0, 0, 0, 0, 0), 0)
    for _ in range(10):
        link.poll(0.0)  # polling sends nothing: no stale setpoint is ever repeated
    assert len(t.sent) == 1
    for _ in range(50):  # 5 s in steps of 100 ms
        link.service()
        mono.t += 0.1
    types = [m.get_type() for m in _decode(t.sent[1:])]
    assert types.count("HEARTBEAT") == 5
    assert types.count("TIMESYNC") == 3  # at 0, 2 and 4 s
    assert types.count("SET_ATTITUDE_TARGET") == 0
    hb = next(m for m in _decode(t.sent[1:]) if m.get_type() == "HEARTBEAT")
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)


def test_timesync_answers_are_matched_by_ts1():
    t = MemoryTransport()
    wall = [1.7e9]
    link = MavlinkLink(t, None, clock=lambda: wall[0])
    ts1 = link.send_timesync()
    vehicle = new_codec(1, 1)
    wall[0] += 0.004
    t.inbox.append(bytes(vehicle.timesync_encode(123_000_000, ts1).pack(vehicle)))
    t.inbox.append(bytes(vehicle.timesync_encode(0, 42).pack(vehicle)))  # the vehicle's own request
    msgs = link.poll(0.0)
    assert [m.get_type() for m in msgs] == ["TIMESYNC", "TIMESYNC"]  # both are returned to the caller
    assert link.timesync.replies == 1
    assert link.timesync.rtt_s == pytest.approx(0.004, abs=1e-6)
    assert link.timesync.offset_s == pytest.approx(0.123 - (1.7e9 + 0.002), abs=1e-5)


def test_close_closes_the_transport_once():
    t = MemoryTransport()
    with MavlinkLink(t) as link:
        assert link.describe() == "memory://test"
    assert t.closed
    link.close()
