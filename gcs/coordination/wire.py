"""The messages between the ground-station parts of one fleet: key expressions and JSON payloads.

Pure (no zenoh import). Documented in docs/fleet-coordination.md; every payload carries
``"schema": "flatgcs-fleet"``, ``"version"`` and ``"kind"``. A decoder that meets anything else raises
WireError (a ValueError) with a one-line reason; the receivers count and drop such frames.

Keys, per fleet (``<fleet>`` is the fleet's name, ``<part>`` a part's id, both ``[A-Za-z0-9_-]{1,32}``)::

    flatgcs/fleet/v1/<fleet>/hello/<part>   JSON, about 4 Hz: the part's vehicles, plan digest, state
    flatgcs/fleet/v1/<fleet>/clock/<part>   JSON, each time the part's lockstep floor moves
    flatgcs/fleet/v1/<fleet>/abort          JSON, a vehicle's fault or a user's abort
    flatgcs/fleet/v1/<fleet>/start          JSON, the real-time start instant (UNIX time)
    flatgcs/fleet/v1/<fleet>/tracks/<part>  JSON, once at the end: its vehicles' estimated tracks
    flatgcs/fleet/v1/<fleet>/landing/<part> JSON, 20 Hz while flying: its vehicles' positions, its step-aside
                                            slot (gcs/coordination/landing_share.py)
    flatgcs/fleet/v1/<fleet>/alive/<part>   liveliness token, held while the part runs
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any

SCHEMA = "flatgcs-fleet"
VERSION = 1
KEY_ROOT = "flatgcs/fleet/v1"
ID_RE = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
STATES = ("agreeing", "agreed", "flying", "done", "refused")
MODES = ("lockstep", "realtime")
MAX_PAYLOAD = 16 << 20  # 16 MiB (tracks of 64 vehicles): a larger frame is dropped unread


class WireError(ValueError):
    """A frame that is not a valid coordination message of this version."""


def check_id(value: str, what: str) -> str:
    if not isinstance(value, str) or not ID_RE.match(value):
        raise ValueError(f"{what} {value!r} must be 1-32 characters of A-Z a-z 0-9 _ - (a Zenoh key chunk)")
    return value


def fleet_root(fleet: str) -> str:
    return f"{KEY_ROOT}/{check_id(fleet, 'fleet name')}"


def key(fleet: str, kind: str, part: str | None = None) -> str:
    """``flatgcs/fleet/v1/<fleet>/<kind>[/<part>]``; part ``*`` for a subscriber's wildcard."""
    root = fleet_root(fleet)
    if kind in ("abort", "start"):
        return f"{root}/{kind}"
    if kind not in ("hello", "clock", "alive", "tracks", "landing"):
        raise ValueError(f"kind {kind!r} is not hello, clock, alive, tracks, landing, abort or start")
    return f"{root}/{kind}/{part if part == '*' else check_id(part or '', 'part id')}"


def part_of_key(key_expr: str) -> str:
    """The last chunk of a hello/clock/alive key: the part id; WireError if it is not a valid id."""
    part = str(key_expr).rsplit("/", 1)[-1]
    if not ID_RE.match(part):
        raise WireError(f"key {key_expr!r} does not end in a part id")
    return part


@dataclass(frozen=True)
class Hello:
    part: str
    vehicles: tuple[str, ...]
    digest: str  # hex SHA-256 of the joint plan (gcs/coordination/digest.py)
    gcs_version: str
    state: str  # agreeing | agreed | flying | done | refused
    host: str = ""
    pid: int = 0
    mode: str = "lockstep"  # lockstep | realtime: every part must fly the same (a hello without it: lockstep)


@dataclass(frozen=True)
class ClockState:
    part: str
    seq: int  # grows with every message of this part
    floor_s: float  # every vehicle of the part still flying has been stepped to at least this vehicle time
    ready_s: float | None  # the latest time one of its vehicles became ready to start, once all are; else None
    active: bool  # False: none of its vehicles flies any more (the others no longer wait for it)


@dataclass(frozen=True)
class Abort:
    origin: str  # a part id, or "user" (gcs abort)
    vehicle: str | None  # the vehicle whose fault it is (None: a user's abort)
    kind: str  # the fault's event kind (failsafe, error) or "user"
    message: str
    t_s: float | None  # the vehicle's time of the fault (None: a user's abort)


def _envelope(kind: str, body: dict[str, Any]) -> bytes:
    return json.dumps({"schema": SCHEMA, "version": VERSION, "kind": kind, **body}, allow_nan=False).encode()


def encode_hello(h: Hello) -> bytes:
    return _envelope("hello", {"part": h.part, "vehicles": list(h.vehicles), "digest": h.digest,
                               "gcs_version": h.gcs_version, "state": h.state, "host": h.host, "pid": h.pid,
                               "mode": h.mode})


def encode_clock(c: ClockState) -> bytes:
    floor = c.floor_s if math.isfinite(c.floor_s) else None
    return _envelope("clock", {"part": c.part, "seq": c.seq, "floor_s": floor, "ready_s": c.ready_s,
                               "active": c.active})


def encode_abort(a: Abort) -> bytes:
    return _envelope("abort", {"origin": a.origin, "vehicle": a.vehicle, "fault_kind": a.kind,
                               "message": a.message, "t_s": a.t_s})


def encode_start(origin: str, start_at_unix_s: float) -> bytes:
    return _envelope("start", {"origin": origin, "start_at_unix_s": float(start_at_unix_s)})


def _open(payload: bytes, kind: str) -> dict[str, Any]:
    if len(payload) > MAX_PAYLOAD:
        raise WireError(f"{kind} frame of {len(payload)} bytes is over {MAX_PAYLOAD}")
    try:
        doc = json.loads(bytes(payload).decode())
    except (UnicodeDecodeError, ValueError) as exc:
        raise WireError(f"{kind} frame is not JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA or doc.get("kind") != kind:
        raise WireError(f"frame is not a {SCHEMA} {kind} message")
    if doc.get("version") != VERSION:
        raise WireError(f"{kind} message version {doc.get('version')!r}, this gcs speaks {VERSION}")
    return doc


def _field(doc: dict[str, Any], name: str, types: type | tuple[type, ...], optional: bool = False) -> Any:
    v = doc.get(name)
    if v is None and optional:
        return None
    if isinstance(v, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        raise WireError(f"field {name!r} = {v!r} has the wrong type")
    if not isinstance(v, types):
        raise WireError(f"field {name!r} = {v!r} has the wrong type")
    return v


def _time(doc: dict[str, Any], name: str, optional: bool) -> float | None:
    v = _field(doc, name, (int, float), optional=optional)
    if v is not None and not math.isfinite(float(v)):
        raise WireError(f"field {name!r} = {v!r} is not finite")
    return None if v is None else float(v)


def decode_hello(payload: bytes) -> Hello:
    d = _open(payload, "hello")
    vehicles = _field(d, "vehicles", list)
    if not vehicles or not all(isinstance(v, str) and ID_RE.match(v) for v in vehicles):
        raise WireError(f"hello vehicles {vehicles!r} are not a list of vehicle ids")
    state = _field(d, "state", str)
    if state not in STATES:
        raise WireError(f"hello state {state!r} is not one of {STATES}")
    part = _field(d, "part", str)
    if not ID_RE.match(part):
        raise WireError(f"hello part {part!r} is not a part id")
    mode = d.get("mode", "lockstep")
    if mode not in MODES:
        raise WireError(f"hello mode {mode!r} is not one of {MODES}")
    return Hello(part=part, vehicles=tuple(vehicles), digest=_field(d, "digest", str),
                 gcs_version=_field(d, "gcs_version", str), state=state, host=str(d.get("host", ""))[:64],
                 pid=int(d["pid"]) if isinstance(d.get("pid"), int) else 0, mode=mode)


def decode_clock(payload: bytes) -> ClockState:
    d = _open(payload, "clock")
    floor = _time(d, "floor_s", optional=True)
    return ClockState(part=_field(d, "part", str), seq=_field(d, "seq", int),
                      floor_s=math.inf if floor is None else floor, ready_s=_time(d, "ready_s", optional=True),
                      active=_field(d, "active", bool))


def decode_abort(payload: bytes) -> Abort:
    d = _open(payload, "abort")
    return Abort(origin=_field(d, "origin", str)[:64], vehicle=_field(d, "vehicle", str, optional=True),
                 kind=_field(d, "fault_kind", str)[:32], message=_field(d, "message", str)[:500],
                 t_s=_time(d, "t_s", optional=True))


def decode_start(payload: bytes) -> tuple[str, float]:
    d = _open(payload, "start")
    t = _time(d, "start_at_unix_s", optional=False)
    assert t is not None
    return _field(d, "origin", str)[:64], t
