"""UDP link of the vehicle: ``udpin`` (listen, reply to the last sender) or ``udpout`` (send first).

Loopback only: any host other than a 127.x.x.x address or ``localhost`` is refused.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass


class LinkError(Exception):
    """A link URL or socket problem a user can fix; the message says how."""


@dataclass(frozen=True)
class LinkUrl:
    """Parsed ``udpin:HOST:PORT`` / ``udpout:HOST:PORT``."""

    kind: str  # "udpin" or "udpout"
    host: str
    port: int


def parse_link_url(url: str) -> LinkUrl:
    """Parse and check a link URL (loopback only)."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout"):
        raise LinkError(f"link {url!r} is not udpin:HOST:PORT or udpout:HOST:PORT (e.g. udpin:127.0.0.1:14560)")
    kind, host, port_s = parts
    try:
        port = int(port_s)
    except ValueError:
        raise LinkError(f"port {port_s!r} in {url!r} is not a number; use 0..65535 (0 = any free port)") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"port {port} in {url!r} is outside 0..65535")
    if kind == "udpout" and port == 0:
        raise LinkError(f"udpout needs the ground station's port, got 0 in {url!r}")
    if host == "localhost":
        host = "127.0.0.1"
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        raise LinkError(f"host {host!r} in {url!r} is not an IP address; use 127.0.0.1") from None
    if not ip.is_loopback:
        raise LinkError(f"host {host} in {url!r} is not loopback; the emulator only talks on 127.0.0.1")
    return LinkUrl(kind, host, port)


class UdpLink:
    """Non-blocking UDP socket with udpin / udpout peer semantics."""

    def __init__(self, url: LinkUrl) -> None:
        self.url = url
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if url.kind == "udpin":
                self.sock.bind((url.host, url.port))
                self.peer: tuple[str, int] | None = None
            else:
                self.sock.bind((url.host, 0))
                self.peer = (url.host, url.port)
        except OSError as e:
            self.sock.close()
            raise LinkError(
                f"cannot bind {url.host}:{url.port} ({e.strerror}); pick another port or use port 0 for a free one"
            ) from None
        self.sock.setblocking(False)
        self.tx_errors = 0

    @property
    def local_address(self) -> tuple[str, int]:
        """(host, port) actually bound."""
        host, port = self.sock.getsockname()[:2]
        return host, port

    def recv(self) -> tuple[bytes, tuple[str, int]] | None:
        """One datagram or None if none is waiting; udpin remembers the sender as the peer."""
        try:
            data, addr = self.sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:  # e.g. ICMP port unreachable reported on Linux
            return None
        if self.url.kind == "udpin":
            self.peer = addr
        return data, addr

    def send(self, data: bytes) -> None:
        """Send to the peer (dropped while no peer is known)."""
        if self.peer is None:
            return
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            self.tx_errors += 1

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
