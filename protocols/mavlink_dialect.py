"""Load pymavlink's MAVLink 2 common dialect, the one wire dialect of the project.

pymavlink picks MAVLink 1 or 2 from the environment variable MAVLINK20 at its first import, so this
module sets it before importing anything from pymavlink. Both the ground station and the emulator
import the dialect from here (protocols/ imports neither side).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
if os.environ["MAVLINK20"] != "1":  # someone asked for MAVLink 1 before us: override, we speak v2 only
    os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import common as mavlink

DIALECT = "common"
"""Name to pass as ``dialect=`` to pymavlink's mavutil.mavlink_connection."""

MAVLink = mavlink.MAVLink
MAVLinkMessage = mavlink.MAVLink_message
MAVLinkBadData = mavlink.MAVLink_bad_data
MAVError = mavlink.MAVError


def new_codec(src_system: int, src_component: int, file: object = None) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/parser with robust parsing (bad bytes become BAD_DATA, not exceptions).

    ``file`` needs a ``write(bytes)`` method if the ``*_send`` helpers are used.
    """
    codec = mavlink.MAVLink(file, srcSystem=src_system, srcComponent=src_component)
    codec.robust_parsing = True
    return codec


def reset_parser(codec: mavlink.MAVLink) -> None:
    """Drop any partial frame held by the parser, so the next datagram is parsed on its own.

    UDP carries whole frames; a truncated frame in one datagram must not swallow the next one.
    """
    codec.buf = bytearray()
    codec.buf_index = 0
    codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    codec.have_prefix_error = False
