"""The impairment proxy itself: real loopback sockets, seeded decisions, bounded queue, counts, the CLI."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time

import pytest

from gcs.errors import LinkError
from gcs.link.impair import Impairment, ImpairmentProxy
from protocols.signing import new_secure_codec, signing_timestamp


class Pair:
    """A 'vehicle' socket behind the proxy and a 'ground station' socket in front of it."""

    def __init__(self, **kw: object) -> None:
        self.veh = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.veh.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.veh.bind(("127.0.0.1", 0))
        self.veh.settimeout(0.5)
        self.gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs.settimeout(0.5)
        self.proxy = ImpairmentProxy(self.veh.getsockname(), **kw).start()

    def up(self, data: bytes) -> None:
        self.gcs.sendto(data, ("127.0.0.1", self.proxy.port))

    def drain(self, sock: socket.socket) -> list[bytes]:
        out = []
        try:
            while True:
                out.append(sock.recv(65535))
        except TimeoutError:
            return out

    def close(self) -> None:
        self.proxy.close()
        self.veh.close()
        self.gcs.close()


def lost_indices(seed: int) -> set[int]:
    p = Pair(up=Impairment(loss=0.1), seed=seed)
    try:
        for i in range(600):
            p.up(i.to_bytes(4, "big"))
            if i % 20 == 19:
                time.sleep(0.01)
        got = {int.from_bytes(d, "big") for d in p.drain(p.veh)}
        assert p.proxy.snapshot()["up"]["lost"] == 600 - len(got)
        return set(range(600)) - got
    finally:
        p.close()


def test_the_same_seed_drops_the_same_datagrams():
    a, b, c = lost_indices(5), lost_indices(5), lost_indices(6)
    assert a == b
    assert a != c
    assert 30 <= len(a) <= 90  # about 10 % of 600


def test_both_directions_and_the_return_address():
    p = Pair()
    try:
        p.up(b"hello")
        data, back = p.veh.recvfrom(100)
        assert data == b"hello"
        p.veh.sendto(b"world", back)
        assert p.gcs.recv(100) == b"world"
        s = p.proxy.snapshot()
        assert (s["up"]["delivered"], s["down"]["delivered"]) == (1, 1)
    finally:
        p.close()


def test_the_queue_is_bounded():
    p = Pair(up=Impairment(delay_ms=300), max_queue=10)
    try:
        for i in range(100):
            p.up(bytes([i]))
        got = p.drain(p.veh)
        s = p.proxy.snapshot()["up"]
        assert len(got) == 10
        assert s["queue_dropped"] == 90
    finally:
        p.close()


def test_corruption_flips_exactly_one_bit_and_duplication_delivers_twice():
    p = Pair(up=Impairment(corrupt=1.0, duplicate=1.0), seed=1)
    try:
        payload = bytes(range(64))
        for _ in range(20):
            p.up(payload)
        got = p.drain(p.veh)
        assert len(got) == 40
        for g in got:
            assert sum(bin(a ^ b).count("1") for a, b in zip(g, payload, strict=True)) == 1
        s = p.proxy.snapshot()["up"]
        assert (s["corrupted"], s["duplicated"]) == (20, 20)
        # the proxy's record of its flips: each delivered copy, in delivery order, naming the bit it flipped
        flips = list(p.proxy.flips)
        assert [f.ordinal for f in flips] == list(range(40))
        assert [f.data for f in flips] == got
        for f in flips:
            assert f.direction == "up"
            assert f.data[f.offset] ^ payload[f.offset] == 1 << f.bit
    finally:
        p.close()


def test_jitter_keeps_order_and_reordering_breaks_it():
    p = Pair(up=Impairment(jitter_ms=20.0), seed=2)
    try:
        for i in range(100):
            p.up(i.to_bytes(2, "big"))
        order = [int.from_bytes(d, "big") for d in p.drain(p.veh)]
        assert order == list(range(100))
    finally:
        p.close()
    p = Pair(up=Impairment(reorder=0.2, reorder_ms=30.0), seed=2)
    try:
        for i in range(100):
            p.up(i.to_bytes(2, "big"))
            time.sleep(0.001)
        order = [int.from_bytes(d, "big") for d in p.drain(p.veh)]
        assert sorted(order) == list(range(100))
        assert order != list(range(100))
        assert p.proxy.snapshot()["up"]["reordered"] > 5
    finally:
        p.close()


def test_signing_refuses_each_duplicate_and_overtaken_frame_as_a_replay():
    key = bytes(range(32))
    tx = new_secure_codec(1, 1)
    tx.enable_signing(key, 0, signing_timestamp())
    rx = new_secure_codec(255, 190)
    rx.enable_signing(key, 0, signing_timestamp(), sign_outgoing=False)
    p = Pair(up=Impairment(duplicate=0.05, reorder=0.05, reorder_ms=15.0), seed=3)
    accepted = []

    def read() -> None:
        try:
            while True:
                for m in rx.parse_buffer(p.veh.recv(1000)) or []:
                    if m.get_type() != "BAD_DATA":
                        accepted.append(m.time_boot_ms)
        except TimeoutError:
            pass

    th = threading.Thread(target=read)
    th.start()
    try:
        for n in range(1500):
            p.up(bytes(tx.attitude_encode(n, 0, 0, 0, 0, 0, 0).pack(tx)))
            if n % 3 == 2:
                time.sleep(0.005)
        th.join()
        s = p.proxy.snapshot()["up"]
    finally:
        p.close()
    assert accepted == sorted(set(accepted))  # what got through is in order, once each
    assert rx.refused["replayed"] >= s["duplicated"] > 30
    assert rx.refused["replayed"] <= s["duplicated"] + s["reordered"]
    assert len(accepted) + rx.refused["replayed"] == 1500 + s["duplicated"]


def test_loopback_only_and_option_checks():
    with pytest.raises(LinkError, match="not a loopback address"):
        ImpairmentProxy(("10.0.0.1", 5))
    with pytest.raises(LinkError, match="not a loopback address"):
        ImpairmentProxy(("127.0.0.1", 5), listen=("0.0.0.0", 0))
    for bad in ({"loss": 1.5}, {"jitter_ms": -1.0}, {"delay_ms": float("nan")}, {"outages": ((1.0, 0.0),)}):
        with pytest.raises(LinkError):
            Impairment(**bad)


def test_gcs_impair_command_line():
    veh = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    veh.bind(("127.0.0.1", 0))
    veh.settimeout(1.0)
    proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", "impair", "--to", f"127.0.0.1:{veh.getsockname()[1]}",
                             "--loss", "0.5", "--seed", "1", "--duration", "3"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = proc.stdout.readline().split()
        assert ready[:2] == ["READY", "udp"]
        port = int(ready[2].rsplit(":", 1)[1])
        g = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(200):
            g.sendto(bytes([i % 256]), ("127.0.0.1", port))
        g.close()
        out, err = proc.communicate(timeout=20)
    finally:
        veh.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    stats = json.loads(out.strip().splitlines()[-1].removeprefix("STATS "))
    assert stats["up"]["received"] == 200
    assert 60 <= stats["up"]["lost"] <= 140
    assert stats["up"]["delivered"] == 200 - stats["up"]["lost"]
