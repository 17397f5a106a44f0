"""What one flipped bit does to a signed MAVLink 2 frame, worked out by field (docs/faults.md).

A signed MAVLink 2 frame is: magic 0xFD | len | incompat_flags | compat_flags | seq | sysid | compid |
msgid (3 bytes, little-endian) | payload (len bytes) | checksum (2) | link id | timestamp (6) | signature (6).
The checksum (CRC-16/MCRF4XX with the message's CRC_EXTRA) covers every byte from ``len`` to the end of
the payload, and a 16-bit CRC catches every single-bit error; the signature (SHA-256 over the frame up
to the signature) covers the checksum, link id and timestamp. So every single flip is refused, except
one case: a flip in ``msgid`` that yields an id outside the dialect. pymavlink cannot look up that id's
CRC_EXTRA, so it returns the frame as ``MAVLink_unknown`` without checking the checksum or the signature:
the emulator ignores it (an unknown message), the ground station counts it in ``bad_frames``.
"""

from __future__ import annotations

from protocols.mavlink_dialect import mavlink, reset_parser
from protocols.signing import new_secure_codec

MSGID_OFFSETS = (7, 8, 9)  # bytes of the 24-bit message id in a MAVLink 2 frame


def frame_bounds(datagram: bytes) -> list[tuple[int, int]]:
    """(start, end) of each MAVLink 2 frame in an unmodified datagram, from the length bytes."""
    out, i = [], 0
    while i + 10 <= len(datagram) and datagram[i] == mavlink.PROTOCOL_MARKER_V2:
        end = i + 10 + datagram[i + 1] + 2 + (13 if datagram[i + 2] & mavlink.MAVLINK_IFLAG_SIGNED else 0)
        out.append((i, end))
        i = end
    return out


def unknown_id_flip(corrupted: bytes, offset: int, bit: int) -> bool:
    """True if the flip at (offset, bit) hit a message-id byte and made an id outside the dialect: the one
    single-bit error that neither the checksum nor the signature is checked for."""
    original = bytearray(corrupted)
    original[offset] ^= 1 << bit
    for start, end in frame_bounds(bytes(original)):
        if start <= offset < end:
            if offset - start not in MSGID_OFFSETS:
                return False
            msgid = int.from_bytes(corrupted[start + 7 : start + 10], "little")
            return msgid not in mavlink.mavlink_map
    return False


def emulator_refusals(datagram: bytes, key: bytes) -> tuple[int, int]:
    """(refused pieces, unknown-id frames) that the emulator counts for this datagram on its own, by its
    rule (firmware_sim/mavlink_endpoint.py): each BAD_DATA piece, one more for a trailing partial frame,
    one for a parser exception; signature failures included (``rx_sig_refused``)."""
    rx = new_secure_codec(1, 1)
    rx.signing.secret_key = key
    reset_parser(rx)
    try:
        msgs = rx.parse_buffer(datagram) or []
    except Exception:
        return 1, 0
    refused = sum(m.get_type() == "BAD_DATA" for m in msgs) + (len(rx.buf) - rx.buf_index > 0)
    unknown = sum(isinstance(m, mavlink.MAVLink_unknown) for m in msgs)
    return refused, unknown
