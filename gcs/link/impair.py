"""A link impairment layer for tests and demos: a loopback UDP proxy between a ground station and a vehicle.

    ground station --udp--> [front 127.0.0.1:P]  ImpairmentProxy  [back] --udp--> vehicle 127.0.0.1:V

The ground station flies ``udp://127.0.0.1:P``; the proxy forwards each datagram to the vehicle and the
vehicle's datagrams back to the last ground-station address it heard (udpin semantics). Each direction
(``up`` = ground station -> vehicle, ``down`` = vehicle -> ground station) has its own ``Impairment``:
loss, fixed delay, jitter (order kept), duplication, reordering (a held-back datagram is overtaken),
corruption (one byte flipped) and outages (everything dropped for a while). Randomness comes from one
seeded ``numpy.random.Generator``; queued datagrams are bounded (``max_queue``; overflow is dropped and
counted). Loopback only. ``inject()`` lets a test play an on-path attacker (forged or replayed frames).

``gcs impair --to 127.0.0.1:V --loss 0.1 --jitter-ms 20 ...`` runs one from the command line.
"""

from __future__ import annotations

import contextlib
import heapq
import ipaddress
import math
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from gcs.errors import LinkError

DIRECTIONS = ("up", "down")
MAX_DATAGRAM = 65535


@dataclass(frozen=True)
class Impairment:
    """What happens to the datagrams of one direction. Probabilities in [0, 1], times in ms."""

    loss: float = 0.0  # drop probability
    delay_ms: float = 0.0  # fixed one-way delay
    jitter_ms: float = 0.0  # extra delay uniform in [0, jitter]; order is kept (a datagram never overtakes)
    duplicate: float = 0.0  # probability a datagram is delivered twice
    reorder: float = 0.0  # probability a datagram is held back by reorder_ms (the next ones overtake it)
    reorder_ms: float = 5.0
    corrupt: float = 0.0  # probability one random byte is flipped
    outages: tuple[tuple[float, float], ...] = ()  # (start_s, duration_s) after the first datagram: drop all

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder", "corrupt"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise LinkError(f"impairment {name} = {v!r} must be a probability in 0..1")
        for name in ("delay_ms", "jitter_ms", "reorder_ms"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= 60_000):
                raise LinkError(f"impairment {name} = {v!r} must be 0..60000 ms")
        for start, dur in self.outages:
            if not (math.isfinite(start) and math.isfinite(dur) and start >= 0 and dur > 0):
                raise LinkError(f"impairment outage ({start!r}, {dur!r}) must be START_S >= 0 and DURATION_S > 0")


@dataclass
class DirectionStats:
    """Counts of one direction."""

    received: int = 0  # datagrams that came in
    delivered: int = 0  # datagrams sent on (duplicates and injections included)
    lost: int = 0  # dropped by the loss rate
    outage_dropped: int = 0  # dropped during an outage
    queue_dropped: int = 0  # dropped because the queue was full
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0
    injected: int = 0  # datagrams put in by inject()
    send_errors: int = 0  # the receiver was not there (e.g. an emulator restarting)


def _loopback(host: str) -> str:
    host = "127.0.0.1" if host == "localhost" else host
    try:
        ok = ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise LinkError(f"impairment proxy: host {host!r} is not a loopback address; it only runs on 127.0.0.1")
    return host


@dataclass(order=True)
class _Queued:
    due: float
    seq: int
    direction: str = field(compare=False)
    data: bytes = field(compare=False)
    flip: tuple[int, int] | None = field(default=None, compare=False)  # (byte offset, bit) if corrupted


@dataclass(frozen=True)
class Flip:
    """One corrupted datagram as delivered: what the receiver got, and which bit the proxy flipped.

    ``ordinal`` is the datagram's place (from 0) among all datagrams delivered in its direction, so a
    test can tell which flips a receiver that stopped reading after N datagrams ever saw."""

    direction: str
    ordinal: int
    data: bytes  # the corrupted datagram
    offset: int  # byte index flipped
    bit: int  # bit flipped in that byte (0 = least significant)


class ImpairmentProxy:
    """The proxy. ``start()`` runs it in a daemon thread (tests), ``serve(stop)`` in the caller's thread.
    A context manager (start / stop)."""

    def __init__(
        self,
        target: tuple[str, int],
        up: Impairment | None = None,
        down: Impairment | None = None,
        *,
        listen: tuple[str, int] = ("127.0.0.1", 0),
        seed: int = 0,
        max_queue: int = 4096,
        clock: Callable[[], float] = time.monotonic,
        tap: Callable[[str, bytes], None] | None = None,
    ) -> None:
        self.target = (_loopback(target[0]), int(target[1]))
        self.impair = {"up": up or Impairment(), "down": down or Impairment()}
        self.rng = np.random.default_rng(seed)
        self.max_queue = max_queue
        self.clock = clock
        self.tap = tap  # sees every datagram that arrives (direction, bytes), before any impairment
        self.stats = {d: DirectionStats() for d in DIRECTIONS}
        self.flips: list[Flip] = []  # every corrupted datagram delivered (duplicates of one included)
        self.client: tuple[str, int] | None = None
        self._queue: list[_Queued] = []
        self._seq = 0
        self._last_due = dict.fromkeys(DIRECTIONS, 0.0)
        self._t0: float | None = None  # the first datagram: outages are timed from it
        self._manual_outage_until = dict.fromkeys(DIRECTIONS, -math.inf)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.front.bind((_loopback(listen[0]), int(listen[1])))
            self.back.bind(("127.0.0.1", 0))
            self.back.connect(self.target)
        except OSError as e:
            self.close()
            raise LinkError(f"impairment proxy: cannot bind {listen[0]}:{listen[1]} ({e.strerror or e}); "
                            "pick another port or 0 for a free one") from None
        for s in (self.front, self.back):
            s.setblocking(False)
            with contextlib.suppress(OSError):
                s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)

    @property
    def port(self) -> int:
        """The front port the ground station sends to."""
        return int(self.front.getsockname()[1])

    # ---- control (any thread) ---------------------------------------------------------------------
    def start_outage(self, duration_s: float, directions: tuple[str, ...] = DIRECTIONS) -> None:
        """Drop everything in these directions for duration_s from now."""
        with self._lock:
            for d in directions:
                self._manual_outage_until[d] = self.clock() + duration_s

    def inject(self, direction: str, data: bytes, delay_s: float = 0.0) -> None:
        """Deliver ``data`` as if it came from the other side (an on-path attacker); not impaired."""
        with self._lock:
            self.stats[direction].injected += 1
            self._push(direction, bytes(data), self.clock() + delay_s)

    def snapshot(self) -> dict[str, dict[str, int]]:
        """Counts per direction (JSON-ready)."""
        with self._lock:
            return {d: asdict(s) for d, s in self.stats.items()}

    # ---- the pump --------------------------------------------------------------------------------
    def _push(self, direction: str, data: bytes, due: float, flip: tuple[int, int] | None = None) -> None:
        if len(self._queue) >= self.max_queue:
            self.stats[direction].queue_dropped += 1
            return
        self._seq += 1
        heapq.heappush(self._queue, _Queued(due, self._seq, direction, data, flip))

    def _in_outage(self, direction: str, now: float) -> bool:
        if now < self._manual_outage_until[direction]:
            return True
        if self._t0 is None:
            return False
        t = now - self._t0
        return any(s <= t < s + d for s, d in self.impair[direction].outages)

    def _admit(self, direction: str, data: bytes, now: float) -> None:
        imp, st, rng = self.impair[direction], self.stats[direction], self.rng
        st.received += 1
        if self.tap is not None:
            self.tap(direction, data)
        if self._t0 is None:
            self._t0 = now
        if self._in_outage(direction, now):
            st.outage_dropped += 1
            return
        if imp.loss and rng.random() < imp.loss:
            st.lost += 1
            return
        flip = None
        if imp.corrupt and data and rng.random() < imp.corrupt:
            b = bytearray(data)
            flip = (int(rng.integers(len(b))), int(rng.integers(8)))
            b[flip[0]] ^= 1 << flip[1]
            data = bytes(b)
            st.corrupted += 1
        base = now + imp.delay_ms / 1000.0
        jitter = rng.random() * imp.jitter_ms / 1000.0 if imp.jitter_ms else 0.0
        if imp.reorder and rng.random() < imp.reorder:
            st.reordered += 1
            due = base + jitter + imp.reorder_ms / 1000.0  # held back; later datagrams overtake it
        else:
            due = max(base + jitter, self._last_due[direction])  # jitter without reordering
            self._last_due[direction] = due
        copies = 2 if imp.duplicate and rng.random() < imp.duplicate else 1
        st.duplicated += copies - 1
        for _ in range(copies):
            self._push(direction, data, due, flip)

    def _deliver_due(self, now: float) -> None:
        while self._queue and self._queue[0].due <= now:
            q = heapq.heappop(self._queue)
            st = self.stats[q.direction]
            try:
                if q.direction == "up":
                    self.back.send(q.data)
                elif self.client is not None:
                    self.front.sendto(q.data, self.client)
                else:
                    st.send_errors += 1
                    continue
                if q.flip is not None:
                    self.flips.append(Flip(q.direction, st.delivered, q.data, *q.flip))
                st.delivered += 1
            except OSError:  # e.g. the vehicle is not there (restarting): counted, the proxy goes on
                st.send_errors += 1

    def _read(self, sock: socket.socket, direction: str, now: float) -> None:
        for _ in range(1024):
            try:
                data, addr = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a vehicle that is down
                continue
            if direction == "up":
                self.client = addr
            self._admit(direction, data, now)

    def serve(self, stop: threading.Event | None = None, until_s: float | None = None) -> None:
        """Run until ``stop`` is set (or until the clock reaches until_s)."""
        stop = stop or self._stop
        while not stop.is_set() and (until_s is None or self.clock() < until_s):
            with self._lock:
                now = self.clock()
                wait = min(0.01, max(0.0, self._queue[0].due - now)) if self._queue else 0.01
            try:
                ready, _, _ = select.select([self.front, self.back], [], [], wait)
            except (InterruptedError, ValueError, OSError):
                if stop.is_set():
                    return
                continue
            with self._lock:
                now = self.clock()
                if self.front in ready:
                    self._read(self.front, "up", now)
                if self.back in ready:
                    self._read(self.back, "down", now)
                self._deliver_due(self.clock())

    def start(self) -> ImpairmentProxy:
        """Serve in a daemon thread."""
        self._thread = threading.Thread(target=self.serve, name="impairment-proxy", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and close the sockets (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        for s in (self.front, self.back):
            s.close()

    def __enter__(self) -> ImpairmentProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


def parse_outage(text: str) -> tuple[float, float]:
    """'START_S:DURATION_S' -> (start, duration); LinkError otherwise."""
    try:
        start, dur = (float(v) for v in text.split(":"))
    except ValueError:
        raise LinkError(f"--outage {text!r} must be START_S:DURATION_S, e.g. 5:2") from None
    return start, dur


def parse_target(text: str) -> tuple[str, int]:
    """'HOST:PORT' (loopback) -> (host, port); LinkError otherwise."""
    host, _, port_s = text.rpartition(":")
    try:
        port = int(port_s)
    except ValueError:
        raise LinkError(f"--to {text!r} must be HOST:PORT, e.g. 127.0.0.1:14560") from None
    if not 1 <= port <= 65535:
        raise LinkError(f"--to {text!r}: port {port} is outside 1..65535")
    return _loopback(host or "127.0.0.1"), port
