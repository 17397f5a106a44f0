"""Fuzz the ground station's whole MAVLink input path, signed and unsigned: random bytes, mutated valid
frames, frames with random payloads (NaN, infinities, huge values) and wrong system ids go through
MavlinkLink.poll -> TelemetryState -> Tracker -> the setpoint encoder -> the wire. Nothing raises, and
every setpoint that reaches the wire is finite and within the tracker's bounds (eps_c, thrust 0..1).
Also the mission parser on random YAML documents (besides tests/mission/test_loader.py's mutations)."""

from __future__ import annotations

import hashlib
import math
import struct

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.control.tracker import Tracker
from gcs.errors import MissionError
from gcs.link.mavlink_link import MavlinkLink
from gcs.mission.loader import parse_mission
from gcs.runtime.vehicle_state import TelemetryState
from gcs.types import RefSample
from protocols.mavlink_dialect import mavlink, new_codec
from protocols.setpoint import encode_attitude_target
from protocols.signing import SigningState, new_secure_codec, signing_timestamp
from protocols.thrust import ThrustCurve
from tests.control.paper_design import PAPER_DESIGN

KEY = bytes(range(100, 132))
TELEMETRY = [mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
             mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_TIMESYNC, mavlink.MAVLINK_MSG_ID_SYS_STATUS,
             mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, mavlink.MAVLINK_MSG_ID_COMMAND_ACK,
             mavlink.MAVLINK_MSG_ID_PARAM_VALUE, mavlink.MAVLINK_MSG_ID_RADIO_STATUS]


class FakeTransport:
    """Feeds the given datagrams; keeps what the link sends."""

    stream = False
    last_error = None

    def __init__(self) -> None:
        self.inbox: list[bytes] = []
        self.sent: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def recv(self, timeout_s: float) -> list[bytes]:
        out, self.inbox = self.inbox, []
        return out

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return "fake://"


def raw_frame(msg_id: int, payload: bytes, sysid: int, compid: int, seq: int, codec: mavlink.MAVLink | None) -> bytes:
    """A MAVLink 2 frame with this (arbitrary) payload, a correct CRC, signed by ``codec`` if given."""
    cls = mavlink.mavlink_map[msg_id]
    payload = payload[: cls.unpacker.size]
    signed = codec is not None and codec.signing.sign_outgoing
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), mavlink.MAVLINK_IFLAG_SIGNED if signed else 0, 0, seq,
                         sysid, compid, msg_id & 0xFFFF, msg_id >> 16)
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    frame = header + payload + struct.pack("<H", crc.crc)
    if signed:
        s = codec.signing
        frame += struct.pack("<BQ", s.link_id, s.timestamp)[:7]
        frame += hashlib.sha256(s.secret_key + frame).digest()[:6]
        s.timestamp += 1
    return frame


special_floats = st.sampled_from([math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, 0.0, -0.0, 1e6])
payload_bytes = st.one_of(
    st.binary(min_size=0, max_size=60),
    st.lists(st.one_of(special_floats, st.floats(width=32, allow_nan=True)), min_size=1, max_size=12).map(
        lambda fs: b"".join(struct.pack("<f", f) for f in fs)),
)


@st.composite
def datagrams(draw: st.DrawFn, signer: mavlink.MAVLink | None) -> list[bytes]:
    out = []
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["random", "frame", "mutated", "wrong_sysid", "concat", "truncated"]))
        if kind == "random":
            out.append(draw(st.binary(max_size=300)))
            continue
        msg_id = draw(st.sampled_from(TELEMETRY))
        sysid = draw(st.integers(0, 255)) if kind == "wrong_sysid" else 1
        frame = raw_frame(msg_id, draw(payload_bytes), sysid, draw(st.integers(0, 255)),
                          draw(st.integers(0, 255)), signer)
        if kind == "mutated":
            b = bytearray(frame)
            for _ in range(draw(st.integers(1, 4))):
                b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
            frame = bytes(b)
        elif kind == "truncated":
            frame = frame[: draw(st.integers(0, len(frame) - 1))]
        elif kind == "concat":
            frame = frame + draw(st.binary(max_size=40)) + frame
        out.append(frame)
    return out


def run_input_path(batches: list[list[bytes]], signed: bool) -> tuple[int, list[mavlink.MAVLink_message]]:
    transport = FakeTransport()
    signing = SigningState(KEY, source="test") if signed else None
    link = MavlinkLink(transport, signing=signing, timesync_period_s=0)
    link.vehicle = (1, 1)
    tel = TelemetryState()
    tracker = Tracker(PAPER_DESIGN, ThrustCurve())
    ref = RefSample((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    sent = 0
    for batch in batches:
        transport.inbox = list(batch)
        for msg in link.poll(0.0):
            tel.update(msg, 0.0)
        state = tel.state()
        if state is None:
            continue
        cmd = tracker.command(ref, state)
        link.send_attitude_target(encode_attitude_target(cmd.roll_r, cmd.pitch_r, state.yaw, cmd.yaw_rate_r,
                                                         cmd.thrust16), 0)
        sent += 1
    plain = new_codec(1, 1)
    out = []
    for raw in transport.sent:
        out += [m for m in plain.parse_buffer(raw) or [] if m.get_type() == "SET_ATTITUDE_TARGET"]
    return sent, out


def check_setpoints(msgs: list[mavlink.MAVLink_message]) -> None:
    eps = PAPER_DESIGN.eps_c
    for m in msgs:
        w, x, y, z = m.q
        assert all(math.isfinite(v) for v in (w, x, y, z, m.thrust, m.body_yaw_rate))
        assert abs(w * w + x * x + y * y + z * z - 1.0) < 1e-5
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        assert abs(roll) <= eps + 1e-6
        assert abs(pitch) <= eps + 1e-6
        assert 0.0 <= m.thrust <= 1.0
        assert m.body_yaw_rate == 0.0  # the mission's yaw-rate input (0), whatever the telemetry says


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(datagrams(None), min_size=1, max_size=8))
def test_unsigned_input_path_never_raises_and_sends_only_bounded_setpoints(batches):
    sent, msgs = run_input_path(batches, signed=False)
    assert len(msgs) == sent
    check_setpoints(msgs)


_SIGNER = new_secure_codec(1, 1)
_SIGNER.enable_signing(KEY, 0, signing_timestamp())


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(datagrams(_SIGNER), min_size=1, max_size=8))
def test_signed_input_path_never_raises_and_sends_only_bounded_setpoints(batches):
    sent, msgs = run_input_path(batches, signed=True)
    assert len(msgs) == sent
    check_setpoints(msgs)


def test_non_finite_telemetry_never_becomes_state():
    """The case the fuzzer is after: a well-formed, genuine frame with NaN fields."""
    tx = new_codec(1, 1)
    tel = TelemetryState()
    tel.update(tx.parse_buffer(bytes(tx.attitude_encode(10, 0, 0, math.nan, 0, 0, 0).pack(tx)))[0], 0.0)
    tel.update(tx.parse_buffer(bytes(tx.local_position_ned_encode(10, math.inf, 0, 0, 0, 0, 0).pack(tx)))[0], 0.0)
    assert tel.state() is None
    assert tel.invalid_samples == 2


json_scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                         st.text(max_size=12))
documents = st.recursive(json_scalars, lambda kids: st.one_of(
    st.lists(kids, max_size=5), st.dictionaries(st.sampled_from(
        ["schema_version", "name", "waypoints", "positions_m", "times_s", "limits", "eps_d_deg", "tracker", "rate_hz",
         "gains", "x", "y", "z", "k1", "k2", "flight", "hover_s", "link", "url", "key_file", "vehicle", "start"]),
        kids, max_size=6)), max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(documents)
def test_random_yaml_documents_raise_only_mission_errors(doc):
    text = yaml.safe_dump(doc)
    error = None
    try:
        parse_mission(text, "fuzz.yaml")
    except MissionError as e:
        error = str(e)
    if error is not None:
        assert "\n" not in error
        assert error.startswith("fuzz.yaml")


def test_extreme_but_finite_telemetry_still_gives_bounded_setpoints():
    tx = new_secure_codec(1, 1)
    tx.enable_signing(KEY, 0, signing_timestamp() + 10**6)
    batches = [[bytes(tx.attitude_encode(10, 3.0, -3.0, 3.4e38, 1e30, -1e30, 0).pack(tx)),
                bytes(tx.local_position_ned_encode(10, 3.4e38, -3.4e38, 1e30, 1e30, -1e30, 3e38).pack(tx))],
               [bytes(tx.attitude_encode(20, 0.1, 0.1, 0.1, 0, 0, 0).pack(tx)),
                bytes(tx.local_position_ned_encode(20, 1e6, 1e-40, -1e6, 0, 0, 0).pack(tx))]]
    sent, msgs = run_input_path(batches, signed=True)
    assert sent == 2
    assert len(msgs) == 2
    check_setpoints(msgs)
