"""A subscriber in its own process: connects to a publisher on 127.0.0.1:PORT and logs what it receives.

Prints READY once subscribed, then writes one JSON line per message to OUT (kind, vehicle, decoded
fields, receive time in ns of CLOCK_MONOTONIC) until the event ("phase", "done") arrives (and, given
EXPECT_TICKS, that many ticks: ticks and events travel on different keys, in no common order) or a timeout.

    python bus_subscriber_proc.py PORT OUT TIMEOUT_S [EXPECT_TICKS]
Uses only protocols.bus and zenoh, as a third-party subscriber would.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import zenoh

from protocols import bus


def main(port: int, out: str, timeout_s: float, expect_ticks: int | None = None) -> int:
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "peer", "listen": {"endpoints": []}, "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }))
    lines = []
    bad = []
    done = []
    ticks = []

    def on_sample(sample: zenoh.Sample) -> None:
        t_rx = time.monotonic_ns()
        try:
            vid, kind = bus.parse_key(str(sample.key_expr))
            value = bus.decode(kind, sample.payload.to_bytes())
        except ValueError as exc:
            bad.append(str(exc))
            return
        lines.append({"kind": kind, "vehicle": vid, "t_rx_ns": t_rx, "value": dataclasses.asdict(value)})
        if kind == "tick":
            ticks.append(True)
        if kind == "event" and value.kind == "phase" and value.message == "done":
            done.append(True)

    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(f"{bus.KEY_ROOT}/*/*", on_sample)
        print("READY", flush=True)
        deadline = time.monotonic() + timeout_s
        while not (done and (expect_ticks is None or len(ticks) >= expect_ticks)) and time.monotonic() < deadline:
            time.sleep(0.01)
        if expect_ticks is None:
            time.sleep(0.2)  # ticks and events travel on different keys: let the last ticks land
        sub.undeclare()
    with open(out, "w") as f:
        for ln in lines:
            f.write(json.dumps(ln) + "\n")
        f.write(json.dumps({"kind": "bad", "errors": bad}) + "\n")
    return 0 if done else 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), *(int(a) for a in sys.argv[4:5])))
