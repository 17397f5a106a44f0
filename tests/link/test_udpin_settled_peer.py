"""udpin with signing (and the Crazyradio bridge): a sender becomes the peer only through settle_peer, so a
datagram from an unauthenticated sender never makes it the peer, not even between its arrival and the
settling (the bridge's telemetry is sent from cflib's thread at any moment: it went to a rogue sender in
that window, seen once in CI)."""

from __future__ import annotations

import socket

from gcs.link.transports import UdpIn


def _sender() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def test_a_settled_udpin_never_points_at_an_unauthenticated_sender():
    t = UdpIn("127.0.0.1", 0)
    gcs, rogue = _sender(), _sender()
    try:
        t.settled = True
        here = t.local_address
        gcs.sendto(b"signed", here)
        assert t.recv(2.0) == [b"signed"]
        assert t.peer is None  # arrived, not yet authenticated
        t.settle_peer(True)
        assert t.peer == gcs.getsockname()
        rogue.sendto(b"unsigned", here)
        assert t.recv(2.0) == [b"unsigned"]
        assert t.peer == gcs.getsockname()  # between arrival and settling too
        t.settle_peer(False)
        assert t.peer == gcs.getsockname()
    finally:
        t.close()
        gcs.close()
        rogue.close()


def test_an_unsettled_udpin_replies_to_the_last_sender():
    t = UdpIn("127.0.0.1", 0)
    a, b = _sender(), _sender()
    try:
        for s in (a, b):
            s.sendto(b"x", t.local_address)
            assert t.recv(2.0) == [b"x"]
            assert t.peer == s.getsockname()
    finally:
        t.close()
        a.close()
        b.close()
