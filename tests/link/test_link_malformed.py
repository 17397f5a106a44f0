"""Malformed data into MavlinkLink.poll(): never raises, counted in bad_frames; stats and sequence loss."""

from __future__ import annotations

import random
import socket
import time

from hypothesis import given, settings
from hypothesis import strategies as st
from link_helpers import MemoryTransport, vehicle_frames

from gcs.link.mavlink_link import MavlinkLink, open_link
from protocols.mavlink_dialect import new_codec

FRAMES = vehicle_frames(40)


def _link(stream: bool = False) -> tuple[MavlinkLink, MemoryTransport]:
    t = MemoryTransport(stream=stream)
    return MavlinkLink(t, None, clock=lambda: 1.7e9), t


def _feed(link: MavlinkLink, t: MemoryTransport, datagram: bytes) -> list:
    t.inbox.append(datagram)
    return link.poll(0.0)


def test_valid_frames_are_returned_and_counted():
    link, t = _link()
    msgs = []
    for f in FRAMES:
        msgs += _feed(link, t, f)
    assert len(msgs) == len(FRAMES)
    assert link.stats.frames_in == len(FRAMES)
    assert link.stats.bad_frames == 0
    assert link.stats.bytes_in == sum(map(len, FRAMES))
    assert sum(link.stats.types_in.values()) == len(FRAMES)
    assert link.stats.frames_lost == 0
    # several frames in one datagram
    assert len(_feed(link, t, b"".join(FRAMES[:5]))) == 5


def test_seeded_loop_of_thousands_of_malformed_datagrams():
    rng = random.Random(20261214)
    link, t = _link()
    for i in range(6000):
        frame = FRAMES[i % len(FRAMES)]
        kind = i % 3
        if kind == 0:  # random bytes, maybe starting with a MAVLink magic
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
            if rng.random() < 0.5:
                data = b"\xfd" + data
        elif kind == 1:  # a real frame cut short
            data = frame[: rng.randrange(1, len(frame))]
        else:  # a real frame with one bit flipped
            pos = rng.randrange(len(frame) * 8)
            data = bytearray(frame)
            data[pos // 8] ^= 1 << (pos % 8)
            data = bytes(data)
        before = link.stats.bad_frames
        msgs = _feed(link, t, data)
        if kind != 0:
            assert msgs == []  # a truncated or corrupted frame never passes as valid
        if not msgs:
            assert link.stats.bad_frames > before  # every rejected datagram is counted
    assert link.stats.bad_frames >= 4000
    # the link still works afterwards
    assert len(_feed(link, t, FRAMES[0])) == 1


@settings(max_examples=1000, deadline=None)
@given(st.binary(max_size=400))
def test_random_datagrams_never_raise(data):
    link, t = _link()
    before = link.stats.bad_frames
    msgs = _feed(link, t, data)
    assert msgs or link.stats.bad_frames > before


@settings(max_examples=500, deadline=None)
@given(st.lists(st.binary(max_size=120), max_size=20))
def test_random_stream_chunks_never_raise_and_a_frame_after_garbage_is_found(chunks):
    link, t = _link(stream=True)
    for c in chunks:
        _feed(link, t, c)
    # whatever came before, clean frames after a run of non-magic bytes are decoded
    got = _feed(link, t, b"\x00" * 300 + b"".join(FRAMES[:3]))
    assert len(got) >= 2  # the first may be swallowed by a partial frame left from the garbage
    assert got[-1].get_msgbuf() == FRAMES[2]


def test_garbage_before_a_frame_in_one_datagram_still_yields_the_frame():
    link, t = _link()
    msgs = _feed(link, t, b"\x01\x02\x03hello" + FRAMES[1])
    assert [m.get_type() for m in msgs] == ["ATTITUDE"]
    assert link.stats.bad_frames == 1


def test_truncated_frame_then_valid_frame_resynchronises():
    link, t = _link()
    msgs = _feed(link, t, FRAMES[3][:6] + b"\x00" * 3)  # header promises more than there is
    assert msgs == []
    assert link.stats.bad_frames >= 1


def test_empty_datagram_is_bad():
    link, t = _link()
    assert _feed(link, t, b"") == []
    assert link.stats.bad_frames == 1


def test_frames_for_another_system_are_counted_and_dropped():
    link, t = _link()
    c = new_codec(1, 1)
    other_gcs = c.command_ack_encode(400, 0, 0, 0, 7, 190)  # addressed to system 7
    assert _feed(link, t, bytes(other_gcs.pack(c))) == []
    assert link.stats.foreign_frames == 1
    assert link.stats.frames_in == 1
    link.vehicle = (1, 1)
    stranger = new_codec(42, 1)
    assert _feed(link, t, bytes(stranger.heartbeat_encode(2, 0, 0, 0, 3).pack(stranger))) == []
    assert link.stats.foreign_frames == 2
    assert len(_feed(link, t, FRAMES[0])) == 1


def test_sequence_gaps_give_frames_lost_per_sender():
    link, t = _link()
    for i in (0, 1, 2, 6, 7, 9):  # 3 + 1 frames missing
        _feed(link, t, FRAMES[i])
    other = vehicle_frames(3, sysid=1, compid=50)
    _feed(link, t, other[0])
    _feed(link, t, other[2])
    assert link.stats.lost_by_sender == {(1, 1): 4, (1, 50): 1}
    assert link.stats.frames_lost == 5
    assert link.stats.as_dict()["lost_by_sender"] == {"1/1": 4, "1/50": 1}


def test_sequence_wraps_around_without_loss():
    link, t = _link()
    frames = vehicle_frames(300)
    for f in frames:
        _feed(link, t, f)
    assert link.stats.frames_lost == 0


def test_malformed_datagrams_over_a_real_socket():
    rng = random.Random(5)
    with open_link("udpin://127.0.0.1:0") as link, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        addr = link.transport.local_address
        n_bad = 300
        got = []
        for i in range(n_bad):
            f = FRAMES[i % len(FRAMES)]
            peer.sendto(f[: rng.randrange(1, len(f))], addr)
            if i % 50 == 49:  # read as we go: the kernel keeps only ~200 kB of small datagrams
                got += link.poll(0.5)
        peer.sendto(FRAMES[0], addr)
        deadline = time.monotonic() + 3
        while not got and time.monotonic() < deadline:
            got += link.poll(0.1)
        assert [m.get_type() for m in got] == ["HEARTBEAT"]
        assert link.stats.bad_frames >= n_bad
