"""Every single-bit flip of real signed MAVLink 2 frames, through a real signing parser: refused, except
exactly the flips ``unknown_id_flip`` names (a message id outside the dialect, never checked)."""

from __future__ import annotations

import os

import pytest

from protocols.signing import new_secure_codec
from tests.faults.flip_effects import emulator_refusals, frame_bounds, unknown_id_flip


def _signed_frames(key: bytes) -> dict[str, bytes]:
    tx = new_secure_codec(255, 190)
    tx.signing.secret_key = key
    tx.signing.link_id = 3
    tx.signing.timestamp = 10**12
    tx.signing.sign_outgoing = True
    msgs = {
        "SET_ATTITUDE_TARGET": tx.set_attitude_target_encode(0, 1, 1, 0, [1, 0, 0, 0], 0.1, -0.2, 0.3, 0.55),
        "HEARTBEAT": tx.heartbeat_encode(6, 8, 0, 0, 4),
        "ATTITUDE": tx.attitude_encode(1234, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0),
        "TIMESYNC": tx.timesync_encode(0, 987654321),
    }
    return {name: bytes(m.pack(tx)) for name, m in msgs.items()}


@pytest.mark.parametrize("name", ["SET_ATTITUDE_TARGET", "HEARTBEAT", "ATTITUDE", "TIMESYNC"])
def test_every_single_bit_flip_is_refused_but_an_unknown_message_id(name):
    key = os.urandom(32)
    frame = _signed_frames(key)[name]
    assert frame_bounds(frame) == [(0, len(frame))]
    assert emulator_refusals(frame, key) == (0, 0)  # the clean frame is accepted
    unknown_flips = 0
    for offset in range(len(frame)):
        for bit in range(8):
            bad = bytearray(frame)
            bad[offset] ^= 1 << bit
            refused, unknown = emulator_refusals(bytes(bad), key)
            if unknown_id_flip(bytes(bad), offset, bit):
                unknown_flips += 1
                assert (refused, unknown) == (0, 1), (offset, bit)
                assert offset in (7, 8, 9)
            else:
                assert refused >= 1, (offset, bit)
                assert unknown == 0, (offset, bit)
    # of the 24 message-id bits, at most the few that land on another common-dialect id are caught
    assert 17 <= unknown_flips <= 24, unknown_flips


def test_two_frames_in_one_datagram_are_split_by_their_lengths():
    key = os.urandom(32)
    f = _signed_frames(key)
    datagram = f["HEARTBEAT"] + f["ATTITUDE"]
    n = len(f["HEARTBEAT"])
    assert frame_bounds(datagram) == [(0, n), (n, len(datagram))]
    bad = bytearray(datagram)
    bad[n + 8] ^= 0x40  # the second frame's message id, middle byte
    assert unknown_id_flip(bytes(bad), n + 8, 6)
    assert emulator_refusals(bytes(bad), key) == (0, 1)
