"""One ground-station part of a fleet on the coordination bus: agreement, clock, abort, liveliness.

``FleetPart`` is handed to fly_fleet (gcs/runtime/fleet_fly.py, ``part=``). Its life:

1. ``open()``: a Zenoh client of the router (loopback by default), a liveliness token
   ``.../alive/<part>``, subscribers for the other parts' hellos, clocks and aborts;
2. ``agree(res)``: publish this part's hello (vehicles, joint-plan digest, state) about 4 times a second
   and wait until gcs/coordination/agreement.py says go; refused or timed out: CoordinationError, and
   nothing has flown (no emulator started);
3. flight: ``remote`` (RemoteParts) extends the part's FleetClock and SharedStart across parts (in lockstep;
   in real time, ``realtime_start()`` gives the real-time shared start the instant every part starts at, and
   ``realtime_done()`` says this part's vehicles ended; every part must fly the same ``mode``); a local
   vehicle's fault is published (``publish_fault``); another part's fault, a user's ``gcs abort``, or a
   part whose liveliness token vanished while its vehicles flew reach ``on_abort``; ``share_landing``
   publishes this part's vehicles' positions for the landing order across parts (landing_share.py);
4. ``finish()`` then ``close()``; ``record()`` is what fleet.json keeps under "coordination".
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import socket
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from gcs.coordination import wire
from gcs.coordination.agreement import judge
from gcs.coordination.digest import plan_digest
from gcs.coordination.remote_clock import RemoteParts
from gcs.coordination.wall_start import PartsWallStart, WallStart
from gcs.errors import GcsError

HELLO_PERIOD_S = 0.25
COORDINATION_VERSION = 1
START_MARGIN_S = 1.0  # real time: the leader's start instant, this long after every part is ready


class CoordinationError(GcsError):
    """The parts of a fleet do not agree, or the coordination bus cannot be reached (exit code 1)."""


def zenoh_client_json5(endpoint: str) -> str:
    """A Zenoh client of one router: no listening, multicast and gossip scouting off."""
    import json

    return json.dumps({"mode": "client", "listen": {"endpoints": []}, "connect": {"endpoints": [endpoint]},
                       "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}})


def open_client(endpoint: str) -> Any:
    """A zenoh session connected to the router at endpoint; CoordinationError (one line) if it cannot."""
    import zenoh

    from gcs.telemetry.config import TelemetryError, _check_endpoint

    try:
        _check_endpoint(endpoint)
    except TelemetryError as exc:
        raise CoordinationError(f"--coordinate: {exc}") from None
    try:
        return zenoh.open(zenoh.Config.from_json5(zenoh_client_json5(endpoint)))
    except Exception as exc:  # zenoh's ZError
        reason = str(exc).split(" at /", 1)[0][:160]  # zenoh appends its source path
        raise CoordinationError(f"--coordinate {endpoint}: cannot reach a Zenoh router there ({reason}); "
                                "start one (gcs router --listen ENDPOINT) or fix the endpoint") from None


class FleetPart:
    """This process's part of the fleet ``fleet`` on the router at ``endpoint``."""

    def __init__(self, fleet: str, vehicles: Sequence[str], fleet_ids: Sequence[str], endpoint: str,
                 timeout_s: float = 30.0, gcs_version: str = "unknown",
                 monotonic: Callable[[], float] = time.monotonic, part_id: str | None = None,
                 mode: str = "lockstep") -> None:
        self.fleet = wire.check_id(fleet, "fleet name")
        self.vehicles = tuple(vehicles)
        self.fleet_ids = tuple(fleet_ids)
        self.endpoint = endpoint
        if mode not in wire.MODES:
            raise ValueError(f"mode {mode!r} is not one of {wire.MODES}")
        self.mode = mode
        self.timeout_s = timeout_s
        self.gcs_version = gcs_version
        self._mono = monotonic
        self.part_id = part_id or f"{self.vehicles[0]}-{secrets.token_hex(3)}"
        wire.check_id(self.part_id, "part id")
        self._lock = threading.Lock()
        self._hellos: dict[str, wire.Hello] = {}
        self._alive: set[str] = set()
        self._gone: set[str] = set()
        self._state = "agreeing"
        self._digest = ""
        self._changed = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._on_abort: Callable[[dict[str, Any]], None] | None = None
        self._early_abort: wire.Abort | None = None
        self._pending: list[dict[str, Any]] = []
        self.remote: RemoteParts | None = None
        self._wall_start: PartsWallStart | None = None  # real time: the start instant across parts
        self._start_msgs: list[tuple[str, float]] = []  # start messages that came before it existed
        self._tracks: dict[str, dict[str, Any]] = {}  # part -> its vehicles' tracks (gcs/coordination/tracks.py)
        self._tracks_cv = threading.Condition()
        self._local_tracks: dict[str, Any] = {}
        self.parts_seen: list[dict[str, Any]] = []
        self.aborts_received: list[dict[str, Any]] = []
        self.parts_lost: list[dict[str, Any]] = []
        self.malformed = 0
        self.publish_errors: list[str] = []
        self.agreed_after_s: float | None = None
        self._session: Any = None
        self._decls: list[Any] = []
        self.landing_peers: Any = None  # gcs/coordination/landing_share.py LandingPeers, once flying
        self._landing_wake = threading.Event()
        self._landing_thread: threading.Thread | None = None
        self._landing_stop = threading.Event()

    # ---- session ---------------------------------------------------------------------------------
    def open(self) -> FleetPart:
        import zenoh

        self._session = open_client(self.endpoint)
        s, f = self._session, self.fleet
        try:
            self._decls = [
                s.declare_subscriber(wire.key(f, "hello", "*"), self._on_hello),
                s.declare_subscriber(wire.key(f, "clock", "*"), self._on_clock),
                s.declare_subscriber(wire.key(f, "abort"), self._on_abort_frame),
                s.declare_subscriber(wire.key(f, "tracks", "*"), self._on_tracks),
                s.declare_subscriber(wire.key(f, "start"), self._on_start),
                s.declare_subscriber(wire.key(f, "landing", "*"), self._on_landing),
                s.liveliness().declare_subscriber(wire.key(f, "alive", "*"), self._on_live, history=True),
                s.liveliness().declare_token(wire.key(f, "alive", self.part_id)),
            ]
            block = self._block = zenoh.CongestionControl.BLOCK
            self._pub_hello = s.declare_publisher(wire.key(f, "hello", self.part_id), congestion_control=block)
            self._pub_clock = s.declare_publisher(wire.key(f, "clock", self.part_id), congestion_control=block,
                                                  express=True)  # no batching: one step waits on it
        except BaseException:
            self.close()
            raise
        t = threading.Thread(target=self._hello_loop, name="gcs-coord-hello", daemon=True)
        t.start()
        self._threads.append(t)
        return self

    def close(self) -> None:
        self._stop.set()
        self._changed.set()
        self._stop_landing()
        for t in self._threads:
            t.join(2.0)
        if self._session is None:
            return
        with contextlib.suppress(Exception):
            self._put_hello()  # the last state (done / refused) before the token goes
        time.sleep(0.1)  # let the last frames reach the router before the session (and the token) go
        for d in reversed(self._decls):
            with contextlib.suppress(Exception):
                d.undeclare()
        self._session.close()
        self._session = None

    def __enter__(self) -> FleetPart:
        return self.open()

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # ---- publishing ------------------------------------------------------------------------------
    def _hello(self) -> wire.Hello:
        return wire.Hello(part=self.part_id, vehicles=self.vehicles, digest=self._digest,
                          gcs_version=self.gcs_version, state=self._state, host=socket.gethostname(),
                          pid=os.getpid(), mode=self.mode)

    def _put_hello(self) -> None:
        if self._digest:
            self._pub_hello.put(wire.encode_hello(self._hello()))

    def _set_state(self, state: str) -> None:
        self._state = state
        self._changed.set()

    def _hello_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._put_hello()
            except Exception as exc:  # the router went away: the liveliness tokens tell every part
                if len(self.publish_errors) < 10:
                    self.publish_errors.append(f"hello: {type(exc).__name__}: {str(exc)[:200]}")
            self._changed.wait(HELLO_PERIOD_S)
            self._changed.clear()

    def _send_clock(self, c: wire.ClockState) -> None:
        try:
            self._pub_clock.put(wire.encode_clock(c))
        except Exception as exc:  # the session is closing or the router is gone: the token tells the others
            self.publish_errors.append(f"clock: {type(exc).__name__}: {str(exc)[:200]}")

    def publish_fault(self, vehicle: str, t_s: float | None, kind: str, message: str) -> None:
        """A vehicle of this part faulted: every other part applies the fleet's policy."""
        a = wire.Abort(origin=self.part_id, vehicle=vehicle, kind=kind, message=message[:500], t_s=t_s)
        try:
            self._session.put(wire.key(self.fleet, "abort"), wire.encode_abort(a),
                              congestion_control=self._block)
        except Exception as exc:  # the router is gone: the other parts see this part's token vanish instead
            self.publish_errors.append(f"{type(exc).__name__}: {str(exc)[:200]}")

    def wrap_run(self, run: Callable[[int, Callable[[], bool]], None]) -> Callable[[int, Callable[[], bool]], None]:
        """fly_fleet's per-vehicle run with its stop flag (Ctrl-C, SIGTERM) watched: the first time the
        operator stops this part, every other part is told (kind "interrupted"), so its vehicles follow the
        fleet's policy, as the other vehicles of one process would (they leave the plan's certificate too)."""
        told = threading.Event()

        def wrapped(i: int, stop: Callable[[], bool]) -> None:
            def watched() -> bool:
                hit = stop()
                if hit and not told.is_set():
                    told.set()
                    self.publish_fault(self.vehicles[0], None, "interrupted",
                                       f"part {self.part_id} (vehicles {','.join(self.vehicles)}) was stopped by "
                                       "its operator (Ctrl-C or SIGTERM): its vehicles land")
                return hit
            run(i, watched)
        return wrapped

    # ---- receiving (zenoh's threads: never raise) -----------------------------------------------
    def _on_hello(self, sample: Any) -> None:
        try:
            h = wire.decode_hello(sample.payload.to_bytes())
            if h.part != wire.part_of_key(str(sample.key_expr)):
                raise wire.WireError("hello part differs from its key")
        except (wire.WireError, ValueError, TypeError):
            self.malformed += 1
            return
        if h.part == self.part_id:
            return
        with self._lock:
            if h.part not in self._gone:
                self._hellos[h.part] = h
        self._changed.set()

    def _on_clock(self, sample: Any) -> None:
        try:
            c = wire.decode_clock(sample.payload.to_bytes())
        except (wire.WireError, ValueError, TypeError):
            self.malformed += 1
            return
        if c.part != self.part_id and self.remote is not None:
            self.remote.update(c)

    def _on_start(self, sample: Any) -> None:
        try:
            origin, t = wire.decode_start(sample.payload.to_bytes())
        except (wire.WireError, ValueError, TypeError):
            self.malformed += 1
            return
        with self._lock:
            ws = self._wall_start
            if ws is None:
                self._start_msgs.append((origin, t))
                del self._start_msgs[:-8]  # a flood before the flight keeps only the latest few
                return
        ws.received(origin, t)

    def _on_abort_frame(self, sample: Any) -> None:
        try:
            a = wire.decode_abort(sample.payload.to_bytes())
        except (wire.WireError, ValueError, TypeError):
            self.malformed += 1
            return
        if a.origin == self.part_id:
            return
        entry = {"vehicle": a.vehicle, "t_s": a.t_s, "kind": a.kind, "message": a.message, "part": a.origin}
        with self._lock:
            self.aborts_received.append({**entry, "received_monotonic_s": self._mono()})
            if self._on_abort is None and self._early_abort is None and self._state in ("agreeing", "agreed"):
                self._early_abort = a
        self._changed.set()
        self._deliver(entry)

    def _deliver(self, entry: dict[str, Any]) -> None:
        """To the flight's callback; between the agreement and the callback, kept for it."""
        with self._lock:
            cb = self._on_abort
            if cb is None and self._state == "flying":
                self._pending.append(entry)
        if cb is not None:
            cb(entry)

    def _on_tracks(self, sample: Any) -> None:
        from gcs.coordination.tracks import decode_tracks

        try:
            part, tracks = decode_tracks(sample.payload.to_bytes())
        except (wire.WireError, ValueError, TypeError):
            self.malformed += 1
            return
        if part == self.part_id:
            return
        with self._tracks_cv:
            self._tracks[part] = tracks
            self._tracks_cv.notify_all()

    def _on_landing(self, sample: Any) -> None:
        from gcs.coordination.landing_share import decode_landing

        try:
            state = decode_landing(sample.payload.to_bytes())
            if state.part != wire.part_of_key(str(sample.key_expr)):
                raise wire.WireError("landing part differs from its key")
        except (wire.WireError, ValueError, TypeError):
            self.malformed += 1
            return
        peers = self.landing_peers
        if peers is not None:
            peers.update(state)

    def _on_live(self, sample: Any) -> None:
        import zenoh

        try:
            part = wire.part_of_key(str(sample.key_expr))
        except wire.WireError:
            self.malformed += 1
            return
        if part == self.part_id:
            return
        if sample.kind == zenoh.SampleKind.PUT:
            with self._lock:
                self._alive.add(part)
            self._changed.set()
            return
        with self._lock:
            self._alive.discard(part)
            self._gone.add(part)
            hello = self._hellos.pop(part, None)
        self._changed.set()
        if self.landing_peers is not None:
            self.landing_peers.drop(part)  # its vehicles stay columns to keep out of; its claim ends
        if self.remote is None or not self.remote.drop(part):
            return  # before the flight (its vehicles are simply missing), or after its vehicles ended
        vehicles = ",".join(hello.vehicles) if hello else "?"
        entry = {"vehicle": hello.vehicles[0] if hello else None, "t_s": None, "kind": "part_lost",
                 "message": f"part {part} (vehicles {vehicles}) left the coordination bus while flying "
                            "(its process ended or lost the router): its vehicles count as faulted",
                 "part": part}
        with self._lock:
            self.parts_lost.append({"part": part, "vehicles": list(hello.vehicles) if hello else None,
                                    "received_monotonic_s": self._mono()})
        self._deliver(entry)

    # ---- agreement -------------------------------------------------------------------------------
    def agree(self, res: Any, progress: Callable[[str], None] = print) -> None:
        """Wait until every part has this joint plan and the parts cover the fleet once; else raise."""
        self._digest = plan_digest(res, self.gcs_version)
        self._changed.set()
        t0 = self._mono()
        progress(f"coordination: part {self.part_id} (vehicles {','.join(self.vehicles)}) of fleet {self.fleet!r}, "
                 f"joint-plan digest {self._digest[:12]}, on {self.endpoint}; waiting for the other parts")
        while True:
            with self._lock:
                others = {p: h for p, h in self._hellos.items() if p in self._alive}
                early = self._early_abort
            if early is not None:
                self._refuse()
                raise CoordinationError(f"fleet {self.fleet!r}: aborted before take-off by {early.origin} "
                                        f"({early.message}); nothing flew")
            v = judge(self._hello(), others, self.fleet_ids)
            if v.status == "refused":
                self._refuse()
                raise CoordinationError(f"fleet {self.fleet!r}: {v.why}; nothing flew")
            if v.status in ("covered", "go") and self._state == "agreeing":
                self._set_state("agreed")  # published at once; every other part said agreed: go too
            if v.status == "go":
                break
            if self._mono() - t0 > self.timeout_s:
                self._refuse()
                raise CoordinationError(
                    f"fleet {self.fleet!r} on {self.endpoint}: after --coordinate-timeout {self.timeout_s:g} s "
                    f"{v.why or 'the other parts have not agreed'}; start the missing parts (gcs fly FLEET.yaml "
                    "--vehicles IDS --coordinate ENDPOINT) or raise --coordinate-timeout; nothing flew")
            self._changed.wait(0.05)
            self._changed.clear()
        self.agreed_after_s = self._mono() - t0
        self.parts_seen = [{"part": h.part, "vehicles": list(h.vehicles), "digest": h.digest,
                            "gcs_version": h.gcs_version, "host": h.host, "pid": h.pid}
                           for h in sorted(others.values(), key=lambda h: h.vehicles)]
        self.remote = RemoteParts(self.part_id, others, send=self._send_clock)  # sent in the vehicle's thread
        self._set_state("flying")
        progress(f"coordination: agreed with {len(others)} other part(s) "
                 f"({'; '.join(p['part'] + ': ' + ','.join(p['vehicles']) for p in self.parts_seen) or 'none'}) "
                 f"after {self.agreed_after_s:.2f} s")

    def _refuse(self) -> None:
        self._set_state("refused")
        if self._session is not None:
            self._put_hello()

    # ---- flight ----------------------------------------------------------------------------------
    def on_abort(self, callback: Callable[[dict[str, Any]], None]) -> None:
        """Another part's fault, a user's abort or a lost part, while this part flies."""
        with self._lock:
            self._on_abort = callback
            pending, self._pending = self._pending, []
        for entry in pending:
            callback(entry)

    def realtime_start(self, margin_s: float = START_MARGIN_S) -> PartsWallStart:
        """Real time (after ``agree``): the start instant across parts, for RealtimeSharedStart's ``remote``.
        The part that flies the fleet's lowest vehicle id picks it (gcs/coordination/wall_start.py)."""
        if self.remote is None:
            raise RuntimeError("realtime_start() before agree()")

        def publish(t: float) -> None:
            try:
                self._session.put(wire.key(self.fleet, "start"), wire.encode_start(self.part_id, t),
                                  congestion_control=self._block)
            except Exception as exc:  # the router is gone: every part sees the tokens vanish instead
                self.publish_errors.append(f"start: {type(exc).__name__}: {str(exc)[:200]}")

        leader = WallStart.leader_of(list(self.vehicles), list(self.fleet_ids))
        first = min(self.fleet_ids)
        leader_part = self.part_id if leader else next(p["part"] for p in self.parts_seen if first in p["vehicles"])
        ws = PartsWallStart(WallStart(leader, publish, margin_s=margin_s), self.remote, leader_part)
        with self._lock:
            self._wall_start = ws
            early, self._start_msgs = self._start_msgs, []
        for origin, t in early:
            ws.received(origin, t)
        return ws

    def realtime_done(self) -> None:
        """Real time: every vehicle of this part has ended; the others no longer count it as flying, so its
        process ending (its liveliness token going) is not a lost part. (In lockstep the clock says so.)"""
        if self.remote is not None:
            self.remote.local_floor(math.inf, active=False)

    def share_landing(self, positions: Callable[[], dict[str, Any]]) -> Any:
        """After ``agree``: the other parts' side of the landing order (LandingPeers, for LandingGuard's
        ``peers``), and a thread that publishes this part's vehicles' positions (``positions()``: vehicle id
        -> Seen) and its step-aside slot every LANDING_PERIOD_S and at once when the slot changes, until
        ``finish``."""
        from gcs.coordination.landing_share import LANDING_PERIOD_S, LandingPeers, encode_landing

        parts = {p["part"]: tuple(p["vehicles"]) for p in self.parts_seen}
        peers = LandingPeers(self.part_id, parts, wake=self._landing_wake.set, monotonic=self._mono)
        pub = self._session.declare_publisher(wire.key(self.fleet, "landing", self.part_id),
                                              congestion_control=self._block, express=True)
        self._decls.append(pub)

        def loop() -> None:
            seq = 0
            while True:
                stopping = self._landing_stop.is_set()
                seq += 1
                try:
                    pub.put(encode_landing(peers.state(seq, positions())))
                except Exception as exc:  # the router is gone: the tokens tell the other parts
                    if len(self.publish_errors) < 10:
                        self.publish_errors.append(f"landing: {type(exc).__name__}: {str(exc)[:200]}")
                if stopping:
                    return
                self._landing_wake.wait(LANDING_PERIOD_S)
                self._landing_wake.clear()

        t = threading.Thread(target=loop, name="gcs-coord-landing", daemon=True)
        t.start()
        self._landing_thread = t
        self.landing_peers = peers
        return peers

    def _stop_landing(self) -> None:
        t = self._landing_thread
        if t is not None:
            self._landing_stop.set()
            self._landing_wake.set()
            t.join(2.0)
            self._landing_thread = None

    def finish(self, watches: dict[str, Any] | None = None, wait_s: float | None = None) -> None:
        """This part's vehicles are done: later aborts and lost parts no longer reach the flight. With
        watches (vehicle id -> VehicleWatch): publish their tracks, then wait up to wait_s for the other
        parts' (those not lost) so the cross-part pairs can be measured."""
        from gcs.coordination.tracks import TRACKS_WAIT_S, encode_tracks, local_tracks

        with self._lock:
            self._on_abort = None
        self._stop_landing()  # its last positions out (the vehicles ended: landed where they are)
        self._set_state("done")
        if watches is None or self._session is None:
            return
        self._local_tracks = local_tracks(watches)
        try:
            self._session.put(wire.key(self.fleet, "tracks", self.part_id), encode_tracks(self.part_id, watches),
                              congestion_control=self._block)
        except Exception as exc:
            self.publish_errors.append(f"tracks: {type(exc).__name__}: {str(exc)[:200]}")
            return
        end = self._mono() + (TRACKS_WAIT_S if wait_s is None else wait_s)
        with self._tracks_cv:
            while True:
                with self._lock:
                    expected = {p["part"] for p in self.parts_seen} - {x["part"] for x in self.parts_lost}
                if expected <= set(self._tracks) or self._mono() >= end:
                    break
                self._tracks_cv.wait(min(0.1, max(0.0, end - self._mono())))

    def fill_pairs(self, doc: dict[str, Any]) -> None:
        """fleet.json's cross-part pairs, measured from the tracks that came (else left null, with a note)."""
        from gcs.coordination.tracks import fill_cross_pairs

        with self._tracks_cv:
            remote = {vid: tr for tracks in self._tracks.values() for vid, tr in tracks.items()}
        n = fill_cross_pairs(doc, self._local_tracks, remote)
        missing = sorted(p["part"] for p in self.parts_seen if p["part"] not in self._tracks)
        doc.setdefault("coordination", {})["cross_part_note"] = (
            f"{n} pair(s) with a vehicle of another part measured from the estimates each part published "
            "(rounded to 0.1 mm; truth stays with each part: measured_truth null)"
            + (f"; no tracks from part(s) {', '.join(missing)}: their pairs are null" if missing else ""))

    def record(self, start_s: float | None) -> dict[str, Any]:
        with self._lock:
            return {
                "coordination_version": COORDINATION_VERSION, "endpoint": self.endpoint,
                "part": {"id": self.part_id, "vehicles": list(self.vehicles)}, "digest": self._digest,
                "gcs_version": self.gcs_version, "parts_seen": list(self.parts_seen),
                "agreed_after_s": self.agreed_after_s, "shared_start_vehicle_time_s": start_s, "mode": self.mode,
                "realtime_start": self._wall_start.report() if self._wall_start is not None else None,
                "aborts_received": list(self.aborts_received), "parts_lost": list(self.parts_lost),
                "malformed_frames": self.malformed, "publish_errors": list(self.publish_errors),
            }
