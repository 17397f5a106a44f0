"""An attacker without the key, as a separate local process: read a live flight.tlog, pick the frames one
side sent (by source system/component id) and send them back to that side, then count what comes back.

    python -m tests.security.reflector TLOG HOST PORT SYSID COMPID COUNT PACE_S    (from the project root)

Prints one JSON line: {"sent": N, "got": M} (M = datagrams that reached the attacker's socket).
"""

from __future__ import annotations

import json
import socket
import sys
import time
from pathlib import Path

from tests.security.attack_helpers import send_counting_replies

SIGNED = 0x01  # MAVLink 2 incompat flag: the frame carries a 13-byte signature


def frames_from(tlog: bytes, src: tuple[int, int]) -> list[bytes]:
    """The MAVLink 2 frames in a tlog (8-byte timestamp + frame, repeated) whose source is ``src``."""
    out, i = [], 0
    while i + 8 + 12 <= len(tlog):
        f = tlog[i + 8 :]
        if f[0] != 0xFD:
            break
        n = 10 + f[1] + 2 + (13 if f[2] & SIGNED else 0)
        if len(f) < n:
            break
        if (f[5], f[6]) == src:
            out.append(bytes(f[:n]))
        i += 8 + n
    return out


def main(argv: list[str]) -> int:
    tlog, host, port, sysid, compid, count, pace_s = argv
    frames: list[bytes] = []
    deadline = time.monotonic() + 20.0
    while len(frames) < int(count) and time.monotonic() < deadline:  # the flight writes its tlog as it goes
        frames = frames_from(Path(tlog).read_bytes(), (int(sysid), int(compid)))
        time.sleep(0.05)
    frames = frames[-int(count):]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sent, got = send_counting_replies(sock, frames, (host, int(port)), float(pace_s), quiet_s=0.5)
    print(json.dumps({"sent": sent, "got": got}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
