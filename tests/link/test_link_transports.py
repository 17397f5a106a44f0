"""Transports and bad links over real sockets, a real pty and real threads as peers."""

from __future__ import annotations

import os
import socket
import sys
import threading
import time

import pytest
from link_helpers import NoisyUdpPeer, free_tcp_port, free_udp_port, vehicle_frames

from gcs.errors import LinkError
from gcs.link.mavlink_link import LINK_REGISTRY, open_link
from gcs.link.transports import Serial, Transport, UdpIn, UdpOut
from protocols.mavlink_dialect import mavlink, new_codec


def test_registry_maps_every_scheme_to_a_transport_class():
    assert set(LINK_REGISTRY) == {"sitl", "udp", "udpin", "tcp", "serial"}
    for cls in LINK_REGISTRY.values():
        assert callable(cls.from_spec)
        for name in ("send", "recv", "close", "describe"):
            assert callable(getattr(cls, name))


def test_udp_to_a_port_where_nothing_listens_fails_within_the_timeout():
    port = free_udp_port()
    url = f"udp://127.0.0.1:{port}"
    with open_link(url) as link:
        assert isinstance(link.transport, Transport)
        t0 = time.monotonic()
        with pytest.raises(LinkError) as info:
            link.wait_heartbeat(1.0)
        elapsed = time.monotonic() - t0
    message = str(info.value)
    assert f"127.0.0.1:{port}" in message
    assert "no MAVLink heartbeat" in message
    assert "is the vehicle on and the URL right?" in message
    assert "connection refused" in message  # Linux reports the ICMP port unreachable
    assert 0.9 <= elapsed < 3.0


def test_a_peer_that_does_not_speak_mavlink_is_named_as_such():
    with NoisyUdpPeer(seed=7) as peer, open_link(f"udp://127.0.0.1:{peer.port}") as link:
        with pytest.raises(LinkError) as info:
            link.wait_heartbeat(1.5)
        assert peer.received >= 1
        assert link.stats.bytes_in > 0
        assert link.stats.frames_in == 0
        assert link.stats.bad_frames >= 1
    message = str(info.value)
    assert "does not speak MAVLink 2" in message
    assert f"udp://127.0.0.1:{peer.port}" in message


def test_tcp_refused_is_a_link_error_naming_the_url():
    url = f"tcp://127.0.0.1:{free_tcp_port()}"
    t0 = time.monotonic()
    with pytest.raises(LinkError) as info:
        open_link(url, connect_timeout_s=2.0)
    assert time.monotonic() - t0 < 3.0
    assert url in str(info.value)
    assert "connection refused" in str(info.value)


def test_serial_device_that_does_not_exist():
    with pytest.raises(LinkError, match="no such serial device /dev/nonexistent"):
        open_link("serial:///dev/nonexistent?baud=57600")


def test_serial_without_pyserial_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "serial", None)  # makes "import serial" raise ImportError
    with pytest.raises(LinkError, match=r"serial support needs pyserial: pip install pyserial"):
        Serial("/dev/nonexistent", 57600)


def test_udpin_binds_and_replies_to_the_last_sender():
    with open_link("udpin://127.0.0.1:0") as link:
        assert isinstance(link.transport, UdpIn)
        port = link.transport.local_address[1]
        assert port > 0
        assert link.describe() == f"udpin://127.0.0.1:{port}"
        link.send_heartbeat()  # nobody has sent yet: dropped, counted
        assert link.transport.dropped_no_peer == 1
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle:
            vehicle.bind(("127.0.0.1", 0))
            vehicle.settimeout(2.0)
            hb = vehicle_frames(1)[0]
            vehicle.sendto(hb, ("127.0.0.1", port))
            assert link.wait_heartbeat(2.0) == (1, 1)
            # wait_heartbeat sent our heartbeat before the vehicle's arrived; now one goes to the vehicle
            link.send_heartbeat()
            data, _ = vehicle.recvfrom(65535)
        rx = new_codec(1, 1)
        msg = rx.parse_buffer(data)[0]
        assert msg.get_type() == "HEARTBEAT"
        assert msg.type == mavlink.MAV_TYPE_GCS
        assert (msg.get_srcSystem(), msg.get_srcComponent()) == (255, 190)


def test_udpin_port_in_use_is_a_link_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(LinkError, match="cannot bind"):
            open_link(f"udpin://127.0.0.1:{port}")


def test_udp_out_transport_sends_and_receives_whole_datagrams():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(2.0)
        with UdpOut("127.0.0.1", peer.getsockname()[1]) as t:
            t.send(b"ping")
            data, addr = peer.recvfrom(100)
            assert data == b"ping"
            peer.sendto(b"a", addr)
            peer.sendto(b"bc", addr)
            got: list[bytes] = []
            deadline = time.monotonic() + 2
            while len(got) < 2 and time.monotonic() < deadline:
                got += t.recv(0.2)
            assert got == [b"a", b"bc"]
        with pytest.raises(LinkError, match="closed"):
            t.recv(0.0)


def _tcp_vehicle(server: socket.socket, frames: list[bytes], received: list[bytes]) -> None:
    conn, _ = server.accept()
    with conn:
        conn.settimeout(2.0)
        received.append(conn.recv(4096))
        blob = b"".join(frames)
        for i in range(0, len(blob), 7):  # frames split across TCP segments
            conn.sendall(blob[i : i + 7])
            time.sleep(0.001)
        time.sleep(0.3)


def _poll_for(link, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        link.poll(0.05)


def test_tcp_stream_reassembles_frames_split_across_chunks():
    frames = vehicle_frames(14)
    received: list[bytes] = []
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        th = threading.Thread(target=_tcp_vehicle, args=(server, frames, received), daemon=True)
        th.start()
        with open_link(f"tcp://127.0.0.1:{server.getsockname()[1]}") as link:
            assert link.wait_heartbeat(2.0) == (1, 1)
            deadline = time.monotonic() + 10  # a limit only: the loop ends when the frames are in
            while link.stats.frames_in < len(frames) and time.monotonic() < deadline:
                link.poll(0.05)
            assert link.stats.frames_in == len(frames)
            assert link.stats.bad_frames == 0
            assert link.stats.frames_lost == 0
            with pytest.raises(LinkError, match="closed the connection"):
                _poll_for(link, 10.0)  # a limit only: it raises as soon as the vehicle closes
        th.join(2)
    assert received
    assert received[0][0] == 0xFD  # our heartbeat, MAVLink 2


def test_serial_over_a_pty_carries_mavlink_both_ways():
    master, slave = os.openpty()
    try:
        with open_link(f"serial://{os.ttyname(slave)}?baud=115200") as link:
            assert link.describe() == f"serial://{os.ttyname(slave)}?baud=115200"
            hb = vehicle_frames(1)[0]
            os.write(master, hb[:5])
            assert link.poll(0.2) == []
            os.write(master, hb[5:])
            assert link.wait_heartbeat(2.0) == (1, 1)
            out = os.read(master, 4096)
            rx = new_codec(1, 1)
            types = [m.get_type() for m in rx.parse_buffer(out) or []]
            assert "HEARTBEAT" in types
            assert link.stats.bad_frames == 0
    finally:
        os.close(master)
        os.close(slave)
