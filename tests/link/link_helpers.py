"""Shared helpers of the gcs.link tests: in-memory transport, real frames, free ports, peers."""

from __future__ import annotations

import random
import socket
import threading

from protocols.mavlink_dialect import new_codec


class MemoryTransport:
    """A Transport whose received datagrams are queued by the test; sent ones are recorded."""

    def __init__(self, stream: bool = False) -> None:
        self.stream = stream
        self.last_error: str | None = None
        self.inbox: list[bytes] = []
        self.sent: list[bytes] = []
        self.closed = False

    def send(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def recv(self, timeout_s: float) -> list[bytes]:
        out, self.inbox = self.inbox, []
        return out

    def close(self) -> None:
        self.closed = True

    def describe(self) -> str:
        return "memory://test"


def vehicle_frames(n: int = 20, sysid: int = 1, compid: int = 1) -> list[bytes]:
    """n real MAVLink 2 frames of assorted types, as a vehicle would send them."""
    c = new_codec(sysid, compid)
    makers = [
        lambda i: c.heartbeat_encode(2, 0, 145, 0, 3),
        lambda i: c.attitude_encode(10 * i, 0.01 * i, -0.02, 0.3, 0.1, 0.2, -0.3),
        lambda i: c.attitude_quaternion_encode(10 * i, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        lambda i: c.local_position_ned_encode(10 * i, 0.5, -0.25, -1.0, 0.01, 0.02, 0.0),
        lambda i: c.sys_status_encode(1, 1, 1, 0, 3900, -1, -1, 0, 0, 0, 0, 0, 0),
        lambda i: c.timesync_encode(123456789 + i, 987654321 + i),
        lambda i: c.command_ack_encode(400, 0, 0, 0, 255, 190),
    ]
    out = []
    for i in range(n):
        msg = makers[i % len(makers)](i)
        out.append(bytes(msg.pack(c)))
        c.seq = (c.seq + 1) % 256
    return out


def free_udp_port() -> int:
    """A loopback UDP port nobody listens on (bound and released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    """A loopback TCP port nobody listens on."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class NoisyUdpPeer:
    """A UDP peer on loopback that answers every datagram with random (non-MAVLink) bytes."""

    def __init__(self, seed: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.rng = random.Random(seed)
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                _data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            self.received += 1
            for _ in range(3):
                junk = bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 80)))
                self.sock.sendto(junk.replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x01"), addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()

    def __enter__(self) -> NoisyUdpPeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
