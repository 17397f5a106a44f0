"""CRTP, the Crazyflie's radio protocol: the packet layouts the bridge and the emulator share.

Only what `gcs bridge crazyradio` uses (docs/radio.md): the header byte, the RPYT attitude setpoint
of the commander port, the log subsystem's TOC / block / data packets, and the link-control and
platform queries cflib makes on connect. One CRTP packet = a header byte + at most 30 payload bytes;
over UDP (cflib's ``udp://`` driver) one datagram carries exactly one packet, with no other framing.

The sign chain of an attitude setpoint (docs/frames.md):

    FirmwareSetpoint (roll_deg, legacy pitch_deg nose-up, yaw_rate_deg_s CCW, thrust16)
      -> cflib ``send_setpoint(roll, pitch, yawrate, thrust)`` arguments: (roll, -pitch_deg, -yaw_rate, thrust)
      -> cflib packs '<fffH' (roll, -pitch, yawrate, thrust): wire pitch = legacy pitch_deg
      -> the firmware's RPYT decoder keeps roll and pitch and inverts the yaw rate: back to FirmwareSetpoint.

``cflib_setpoint_args`` is the bridge's step, ``firmware_setpoint_from_rpyt`` the firmware's.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

from protocols.setpoint import FirmwareSetpoint
from protocols.thrust import THRUST16_MAX

MAX_PAYLOAD = 30  # bytes after the header

# Ports (CRTP header bits 7..4)
PORT_CONSOLE = 0x0
PORT_PARAM = 0x2
PORT_COMMANDER = 0x3
PORT_MEM = 0x4
PORT_LOG = 0x5
PORT_PLATFORM = 0xD
PORT_LINKCTRL = 0xF

# Log port channels and commands (protocol version >= 4: the "V2" TOC with 16-bit ids)
LOG_CH_TOC, LOG_CH_SETTINGS, LOG_CH_DATA = 0, 1, 2
TOC_CMD_ITEM_V2, TOC_CMD_INFO_V2 = 2, 3
LOG_CMD_DELETE, LOG_CMD_START, LOG_CMD_STOP, LOG_CMD_RESET = 2, 3, 4, 5
LOG_CMD_CREATE_V2, LOG_CMD_APPEND_V2 = 6, 7
LOG_MAX_BLOCKS = 16
LOG_MAX_OPS = 128
LOG_MAX_BLOCK_BYTES = 26  # a log data packet: block id (1) + timestamp (3) + 26 bytes of values

# Link control (port 15) channels; platform (port 13) channel and command
LINKCTRL_ECHO, LINKCTRL_SOURCE, LINKCTRL_SINK = 0, 1, 2
LINKCTRL_SOURCE_TEXT = b"Bitcraze Crazyflie"  # cflib looks for this text to ask for the protocol version
PLATFORM_CH_VERSION = 1
VERSION_GET_PROTOCOL, VERSION_GET_FIRMWARE = 0, 1
MEM_CH_INFO, MEM_CMD_INFO_NBR = 0, 1
NULL_HEADER = 0xFF  # port 15, channel 3: the empty packet (radio keep-alive, cflib's UDP scan probe)

# Log variable type codes (the TOC's type byte, low nibble)
LOG_TYPES: dict[int, tuple[str, str]] = {
    0x01: ("uint8_t", "<B"), 0x02: ("uint16_t", "<H"), 0x03: ("uint32_t", "<I"),
    0x04: ("int8_t", "<b"), 0x05: ("int16_t", "<h"), 0x06: ("int32_t", "<i"),
    0x07: ("float", "<f"), 0x08: ("FP16", "<e"),
}
LOG_FLOAT = 0x07

RPYT = struct.Struct("<fffH")  # roll [deg], pitch [deg, wire sign], yaw rate [deg/s, wire sign], thrust


def header(port: int, channel: int) -> int:
    """The header byte: port in bits 7..4, bits 3..2 set (link compatibility), channel in bits 1..0."""
    return ((port & 0x0F) << 4) | 0x0C | (channel & 0x03)


def split_header(h: int) -> tuple[int, int]:
    """(port, channel) of a header byte."""
    return (h >> 4) & 0x0F, h & 0x03


def packet(port: int, channel: int, payload: bytes) -> bytes:
    """One CRTP packet as the UDP driver sends it (header byte + payload)."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"CRTP payload of {len(payload)} bytes is over {MAX_PAYLOAD}")
    return bytes((header(port, channel),)) + payload


# ---- the attitude setpoint -------------------------------------------------------------------
def cflib_setpoint_args(sp: FirmwareSetpoint) -> tuple[float, float, float, int]:
    """Arguments for cflib's ``Commander.send_setpoint`` so that the firmware ends with ``sp``.

    cflib negates pitch before packing (its pitch is nose-down positive, like the paper's theta) and the
    firmware inverts the packet's yaw rate (cflib's yaw rate is clockwise positive, nose right)."""
    return sp.roll_deg, -sp.pitch_deg, -sp.yaw_rate_deg_s, int(sp.thrust16)


def pack_rpyt_wire(roll_deg: float, pitch_wire_deg: float, yaw_rate_wire_deg_s: float, thrust16: int) -> bytes:
    """The commander port's RPYT payload, fields as on the wire (what cflib packs)."""
    return RPYT.pack(roll_deg, pitch_wire_deg, yaw_rate_wire_deg_s, thrust16)


def firmware_setpoint_from_rpyt(payload: bytes) -> FirmwareSetpoint:
    """The firmware's RPYT decoder: wire pitch is the legacy pitch; the yaw rate is inverted.
    Raises ValueError on a short payload or a non-finite angle (the thrust rules come later)."""
    if len(payload) < RPYT.size:
        raise ValueError(f"RPYT setpoint needs {RPYT.size} bytes, got {len(payload)}")
    roll, pitch, yawrate, thrust = RPYT.unpack_from(payload)
    if not all(math.isfinite(v) for v in (roll, pitch, yawrate)):
        raise ValueError("RPYT setpoint has a non-finite field")
    return FirmwareSetpoint(roll_deg=roll, pitch_deg=pitch, yaw_rate_deg_s=-yawrate,
                            thrust16=min(THRUST16_MAX, thrust))


# ---- the log subsystem ------------------------------------------------------------------------
@dataclass(frozen=True)
class LogVariable:
    """One entry of the log TOC."""

    group: str
    name: str
    type_code: int = LOG_FLOAT

    @property
    def full_name(self) -> str:
        return f"{self.group}.{self.name}"


# What the bridge logs, in firmware units: world z-up metres and m/s; degrees with the legacy pitch
# (nose up positive) and yaw counter-clockwise; battery volts; body rates (FLU) in deg/s.
STATE_BLOCK = ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z",
               "stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz")
ATTITUDE_BLOCK = ("stabilizer.roll", "stabilizer.pitch", "stabilizer.yaw", "pm.vbat", "gyro.x", "gyro.y", "gyro.z")
# Fetched as half floats so one packet holds the attitude block (4 x 4 + 3 x 2 = 22 of 26 bytes); every
# other variable as float. FP16 keeps 11 significant bits: 0.06 deg/s at 100 deg/s.
FETCH_AS: dict[str, str] = {"gyro.x": "FP16", "gyro.y": "FP16", "gyro.z": "FP16"}
LOG_TOC: tuple[LogVariable, ...] = tuple(
    LogVariable(*full.split(".")) for full in (*STATE_BLOCK, *ATTITUDE_BLOCK)
)


def toc_crc(toc: tuple[LogVariable, ...]) -> int:
    """A CRC32 over the TOC's names and types (cflib caches a TOC under it)."""
    text = ";".join(f"{v.full_name}:{v.type_code}" for v in toc)
    return zlib.crc32(text.encode("ascii")) & 0xFFFFFFFF


def toc_info_v2(count: int, crc: int) -> bytes:
    """Answer to TOC_CMD_INFO_V2: count (uint16), CRC (uint32), max blocks, max ops."""
    return struct.pack("<BHIBB", TOC_CMD_INFO_V2, count, crc, LOG_MAX_BLOCKS, LOG_MAX_OPS)


def toc_item_v2(index: int, var: LogVariable) -> bytes:
    """Answer to TOC_CMD_ITEM_V2: id (uint16), type, group NUL name NUL."""
    return (struct.pack("<BHB", TOC_CMD_ITEM_V2, index, var.type_code)
            + var.group.encode("ascii") + b"\0" + var.name.encode("ascii") + b"\0")


def log_data(block_id: int, time_ms: int, values: bytes) -> bytes:
    """A log data payload: block id, 24-bit little-endian timestamp [ms], the values."""
    t = time_ms & 0xFFFFFF
    return bytes((block_id & 0xFF, t & 0xFF, (t >> 8) & 0xFF, (t >> 16) & 0xFF)) + values


def parse_log_data(payload: bytes) -> tuple[int, int, bytes]:
    """(block id, 24-bit timestamp [ms], values) of a log data payload; ValueError if too short."""
    if len(payload) < 4:
        raise ValueError(f"log data needs at least 4 bytes, got {len(payload)}")
    return payload[0], payload[1] | (payload[2] << 8) | (payload[3] << 16), bytes(payload[4:])


def pack_log_value(type_code: int, value: float) -> bytes:
    """A value in a log type (integers rounded and clamped to the type's range)."""
    if type_code not in LOG_TYPES:
        raise ValueError(f"log type {type_code} is not one of {sorted(LOG_TYPES)}")
    fmt = LOG_TYPES[type_code][1]
    if fmt in ("<f", "<e"):
        return struct.pack(fmt, value)
    bits = struct.calcsize(fmt) * 8
    lo, hi = (0, (1 << bits) - 1) if fmt[1].isupper() else (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    return struct.pack(fmt, max(lo, min(hi, round(value))))


def log_type_size(type_code: int) -> int:
    """Bytes of one value of a log type."""
    if type_code not in LOG_TYPES:
        raise ValueError(f"log type {type_code} is not one of {sorted(LOG_TYPES)}")
    return struct.calcsize(LOG_TYPES[type_code][1])


def paper_euler_from_log(roll_deg: float, pitch_legacy_deg: float, yaw_deg: float) -> tuple[float, float, float]:
    """stabilizer.roll / .pitch / .yaw [deg] (legacy pitch: nose up positive; yaw counter-clockwise) ->
    the paper's (phi, theta, psi) [rad]: theta = -legacy pitch, so a positive theta is nose down."""
    return math.radians(roll_deg), -math.radians(pitch_legacy_deg), math.radians(yaw_deg)
