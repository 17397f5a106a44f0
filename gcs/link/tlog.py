"""flight.tlog: every MAVLink frame in and out, in the standard telemetry-log format.

Each record is an 8-byte big-endian unsigned timestamp (microseconds since the Unix epoch) followed by
the raw frame bytes, exactly what pymavlink's ``mavlogdump.py`` and MAVProxy read. Every write is
flushed to the operating system, so the file is complete up to the last frame even if the process
is killed; the frames read in one poll of the link are flushed together, at the end of the poll (one
system call for a tick's telemetry instead of one per frame).

The stamps are the link's wall clock, except where ``use_clock`` gives the writer its own: a lockstep
flight runs faster than real time, so `gcs fly` stamps its frames with the Unix time of the start plus
the vehicle's time, and third-party tools (mavsummarize, MAVExplorer) see the flight's real duration.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import LinkError

_TS = struct.Struct(">Q")
MAVLINK1_MAGIC = 0xFE
MAVLINK2_MAGIC = 0xFD


class TlogWriter:
    """Append frames to a .tlog file. A context manager."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)  # private: signed frames
            os.fchmod(fd, 0o600)  # whatever the umask, and a file that existed before
            self._f = os.fdopen(fd, "wb")
        except OSError as e:
            raise LinkError(f"cannot write the telemetry log {str(self.path)!r}: {e.strerror or e}") from None
        self.records = 0
        self._now_us: Callable[[], float] | None = None

    def use_clock(self, now_us: Callable[[], float]) -> None:
        """Stamp every later record with now_us() [us since the Unix epoch] instead of the time the caller
        passes (lockstep: the start's Unix time plus the vehicle's time)."""
        self._now_us = now_us

    def write(self, raw_frame: bytes, unix_time_us: int, flush: bool = True) -> None:
        """One record: timestamp [us since the Unix epoch] + the frame; flushed at once unless ``flush`` is
        False (then the caller calls ``flush()`` when its batch is written)."""
        if self._f.closed:
            return
        if self._now_us is not None:
            unix_time_us = int(self._now_us())
        self._f.write(_TS.pack(max(0, int(unix_time_us))) + bytes(raw_frame))
        if flush:
            self._f.flush()
        self.records += 1

    def flush(self) -> None:
        """Hand what was written to the operating system."""
        if not self._f.closed:
            self._f.flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class TlogRecord:
    """One frame of a .tlog."""

    unix_time_us: int
    frame: bytes

    @property
    def msgid(self) -> int:
        """MAVLink message id from the frame header."""
        if self.frame[0] == MAVLINK2_MAGIC:
            return self.frame[7] | (self.frame[8] << 8) | (self.frame[9] << 16)
        return self.frame[5]


def frame_length(buf: bytes, offset: int = 0) -> int:
    """Length of the MAVLink frame starting at ``offset`` (from its header); ValueError if not a frame."""
    if len(buf) - offset < 3:
        raise ValueError("truncated frame header")
    magic, payload_len = buf[offset], buf[offset + 1]
    if magic == MAVLINK2_MAGIC:
        signed = buf[offset + 2] & 0x01
        return 10 + payload_len + 2 + (13 if signed else 0)
    if magic == MAVLINK1_MAGIC:
        return 6 + payload_len + 2
    raise ValueError(f"byte 0x{magic:02x} at {offset} is not a MAVLink magic")


def read_tlog(path: str | Path) -> list[TlogRecord]:
    """All records of a .tlog written by TlogWriter (for tests and tools); ValueError if malformed."""
    data = Path(path).read_bytes()
    out: list[TlogRecord] = []
    i = 0
    while i < len(data):
        if len(data) - i < _TS.size:
            raise ValueError(f"truncated timestamp at byte {i}")
        (t_us,) = _TS.unpack_from(data, i)
        i += _TS.size
        n = frame_length(data, i)
        if i + n > len(data):
            raise ValueError(f"truncated frame at byte {i}")
        out.append(TlogRecord(t_us, data[i : i + n]))
        i += n
    return out
