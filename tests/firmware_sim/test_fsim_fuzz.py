"""Fuzz the MAVLink input: random, mutated, truncated and foreign frames are counted, never fatal."""

import math
import struct
import time

import numpy as np
import pytest
from fsim_process import Client, Sim
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.clock import ManualClock
from firmware_sim.link import UdpLink, parse_link_url
from firmware_sim.mavlink_endpoint import Endpoint
from firmware_sim.params import SimConfig
from firmware_sim.vehicle import Vehicle
from protocols.mavlink_dialect import mavlink, new_codec
from protocols.thrust import ThrustCurve

HOVER01 = ThrustCurve().hover_thrust16 / 65535


def make_endpoint(seed: int = 0) -> Endpoint:
    cfg = SimConfig(sensing="loco", start="airborne", start_position_m=(0.0, 0.0, 1.0))
    v = Vehicle(cfg, np.random.default_rng(seed))
    return Endpoint(v, UdpLink(parse_link_url("udpin:127.0.0.1:0")), ManualClock(), "lockstep")


def valid_frames(rng: np.random.Generator, target_system: int = 1) -> list[bytes]:
    tx = new_codec(255, 190)
    f = [float(x) for x in rng.normal(size=6)]
    msgs = [
        tx.set_attitude_target_encode(1, target_system, 1, 3, [1.0, 0.0, 0.0, 0.0], 0, 0, f[0], HOVER01),
        tx.set_attitude_target_encode(1, target_system, 1, 3, [f[1], f[2], f[3], f[4]], f[5], 0, float("nan"), 2.0),
        tx.command_long_encode(target_system, 1, int(rng.integers(0, 65536)), 0, *f[:6], 0.0),
        tx.param_set_encode(target_system, 1, b"RATE_RLL_KP", f[0] * 100, 9),
        tx.param_request_read_encode(target_system, 1, b"NOPE", int(rng.integers(-5, 40))),
        tx.timesync_encode(0, int(rng.integers(0, 2**62))),
        tx.heartbeat_encode(6, 8, 0, 0, 0),
        tx.param_request_list_encode(target_system, 1),
    ]
    return [bytes(m.pack(tx)) for m in msgs]


def mutate(rng: np.random.Generator, frame: bytes) -> bytes:
    b = bytearray(frame)
    kind = int(rng.integers(0, 6))
    if kind == 0:  # flip bytes
        for _ in range(int(rng.integers(1, 6))):
            b[int(rng.integers(0, len(b)))] ^= int(rng.integers(1, 256))
    elif kind == 1:  # truncate
        b = b[: int(rng.integers(0, len(b)))]
    elif kind == 2:  # random bytes behind a MAVLink 2 start byte
        b = bytearray([0xFD]) + bytearray(rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes())
    elif kind == 3:  # unknown (foreign dialect) message id with a plausible header
        payload = rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
        msgid = int(rng.integers(60000, 2**24))
        hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 255, 190, msgid & 0xFFFF, msgid >> 16)
        b = bytearray(hdr + payload + b"\x00\x00")
    elif kind == 4:  # two frames glued, the first one cut
        b = b[: max(1, len(b) // 2)] + bytearray(frame)
    elif len(b) > 1:  # bad length byte
        b[1] = int(rng.integers(0, 256))
    return bytes(b)


def test_thousands_of_mutated_frames_are_counted_and_survived():
    ep = make_endpoint()
    rng = np.random.default_rng(42)
    n = 0
    foreign = 0
    for i in range(12000):
        frames = valid_frames(rng, target_system=7 if i % 10 == 0 else 1)
        frame = frames[int(rng.integers(0, len(frames)))]
        if i % 10 == 0:
            ep.handle_datagram(frame)  # well-formed, for another system
            foreign += frame[7] in (82, 76, 23, 20, 21)  # msg ids with a target_system
        else:
            ep.handle_datagram(mutate(rng, frame))
        n += 1
        if i % 997 == 0:  # and some pure noise
            ep.handle_datagram(rng.integers(0, 256, int(rng.integers(0, 600)), dtype=np.uint8).tobytes())
            n += 1
    c = ep.counters
    assert c.rx_datagrams == n
    assert c.rx_bad > 8000  # most mutations break the CRC or the framing
    assert c.rx_foreign >= foreign > 500
    assert c.rx_handler_errors == 0
    # The vehicle still flies and its state is finite.
    before = ep.vehicle.tick
    steps = c.lockstep_steps
    ep.handle_datagram(valid_frames(rng)[0])
    assert ep.counters.lockstep_steps == steps + 1
    assert ep.vehicle.tick == before + 10
    assert all(math.isfinite(x) for x in (*ep.vehicle.truth.p_W, *ep.vehicle.estimate.p_W))
    ep.link.close()


def test_nan_setpoints_are_rejected_without_stepping():
    ep = make_endpoint()
    tx = new_codec(255, 190)
    m = tx.set_attitude_target_encode(1, 1, 1, 3, [float("nan"), 0.0, 0.0, 0.0], 0, 0, 0.0, 0.5)
    ep.handle_datagram(bytes(m.pack(tx)))
    m = tx.set_attitude_target_encode(1, 1, 1, 3, [1.0, 0.0, 0.0, 0.0], 0, 0, 0.0, 1.5)
    ep.handle_datagram(bytes(m.pack(tx)))
    assert ep.counters.setpoints_rejected == 2
    assert ep.counters.lockstep_steps == 0
    assert ep.vehicle.tick == 0
    ep.link.close()


def test_nan_command_is_denied_and_changes_nothing():
    ep = make_endpoint()
    ep.link.peer = ep.link.local_address  # read our own replies
    tx = new_codec(255, 190)
    for cmd in (400, 246):
        ep.handle_datagram(bytes(tx.command_long_encode(1, 1, cmd, 0, float("nan"), 0, 0, 0, 0, 0, 0).pack(tx)))
    assert ep.vehicle.commander.armed
    assert ep.vehicle.boots == 1
    rx = new_codec(1, 1)
    acks = []
    while (got := ep.link.recv()) is not None:
        acks += [m for m in rx.parse_buffer(got[0]) or [] if m.get_type() == "COMMAND_ACK"]
    denied = mavlink.MAV_RESULT_DENIED
    assert [(a.command, a.result) for a in acks] == [(400, denied), (246, denied)]
    assert ep.counters.rx_handler_errors == 0
    ep.link.close()


def test_signed_frames_are_accepted():
    ep = make_endpoint()
    tx = new_codec(255, 190)
    tx.signing.secret_key = bytes(range(32))
    tx.signing.sign_outgoing = True
    tx.signing.link_id = 1
    tx.signing.timestamp = 12345
    buf = bytes(tx.set_attitude_target_encode(1, 1, 1, 3, [1.0, 0.0, 0.0, 0.0], 0, 0, 0.0, 0.5).pack(tx))
    assert buf[2] & 0x01  # MAVLINK_IFLAG_SIGNED
    ep.handle_datagram(buf)
    assert ep.counters.lockstep_steps == 1
    assert ep.counters.rx_bad == 0
    ep.link.close()


@pytest.fixture(scope="module")
def shared_endpoint():
    ep = make_endpoint(1)
    yield ep
    ep.link.close()


@given(data=st.binary(max_size=400))
@settings(max_examples=1500, deadline=None)
def test_any_bytes_are_survived(shared_endpoint, data):
    ep = shared_endpoint
    before = ep.counters.rx_datagrams
    ep.handle_datagram(data)
    assert ep.counters.rx_datagrams == before + 1
    assert ep.counters.rx_handler_errors == 0


def test_fuzz_over_real_udp_then_fly():
    sim = Sim("--listen", "udpin:127.0.0.1:0", "--start", "airborne", "--sensing", "perfect")
    c = Client(sim.port)
    try:
        c.hello()
        rng = np.random.default_rng(9)
        sock = c.conn.port
        addr = ("127.0.0.1", sim.port)
        for i in range(3000):
            frames = valid_frames(rng, target_system=3)
            sock.sendto(mutate(rng, frames[i % len(frames)]), addr)
            if i % 100 == 99:
                # flow control: a TIMESYNC answered means the vehicle has read everything sent before it (one
                # socket, in order), so a loaded vehicle never has fuzz dropped by a full receive buffer
                ts1 = 10**15 + i
                c.mav.timesync_send(0, ts1)
                deadline = time.monotonic() + 10.0
                while (m := c.wait("TIMESYNC", 1.0)) is None or m.ts1 != ts1:
                    assert time.monotonic() < deadline, f"no TIMESYNC answer after {i + 1} fuzz datagrams"
        c.drain(0.3)
        c.step(thrust16=0)
        for _ in range(60):  # lockstep: SYS_STATUS falls due at 2 Hz of sim time
            c.setpoint(thrust16=40621)
        status = c.wait("SYS_STATUS", 5.0)
        assert status is not None
        assert status.errors_comm > 2000
        assert sim.proc.poll() is None
    finally:
        c.close()
        assert sim.stop() == 0
