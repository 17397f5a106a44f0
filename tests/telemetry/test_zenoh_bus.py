"""Real Zenoh sessions on loopback: every published sample reaches a subscriber process, in order."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from net_ports import free_port

from gcs.runtime.sample import FlightEvent, TickSample
from gcs.telemetry import TelemetryConfig
from gcs.telemetry.config import TelemetryError
from gcs.telemetry.subscriber import BusSubscriber
from gcs.telemetry.zenoh_pub import ZenohPublisher
from protocols import bus

ROOT = Path(__file__).resolve().parents[2]
PROC = Path(__file__).parent / "bus_subscriber_proc.py"


def test_default_config_is_a_loopback_peer_without_scouting():
    conf = json.loads(TelemetryConfig().as_json5())
    assert conf == {
        "mode": "peer", "listen": {"endpoints": ["tcp/127.0.0.1:7447"]}, "connect": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }
    sub = json.loads(TelemetryConfig.loopback_subscriber(7500).as_json5())
    assert sub["listen"]["endpoints"] == []
    assert sub["connect"]["endpoints"] == ["tcp/127.0.0.1:7500"]
    router = json.loads(TelemetryConfig.for_router("tcp/10.1.2.3:7447").as_json5())
    assert router["mode"] == "client"
    assert router["connect"]["endpoints"] == ["tcp/10.1.2.3:7447"]
    with pytest.raises(TelemetryError, match="PROTO/HOST:PORT"):
        TelemetryConfig(connect=("10.1.2.3:7447",))
    with pytest.raises(TelemetryError, match="does not exist"):
        TelemetryConfig.from_file("/nonexistent/zenoh.json5")


def test_user_json5_file_and_a_port_in_use(tmp_path, port):
    f = tmp_path / "z.json5"
    f.write_text(f"{{mode: 'peer', // a JSON5 comment\n listen: {{endpoints: ['tcp/127.0.0.1:{port}']}},"
                 " scouting: {multicast: {enabled: false}, gossip: {enabled: false}}}")
    with ZenohPublisher(TelemetryConfig.from_file(f), "cf1") as pub, \
            BusSubscriber(TelemetryConfig.loopback_subscriber(port)) as sub:
        assert pub.wait_for_subscriber(5.0)
        pub.publish_event(FlightEvent(1.0, "info", "from a JSON5 config"))
        assert pub.flush(5.0)
        m = sub.get(5.0)
        assert (m.vehicle_id, m.kind, m.value.message) == ("cf1", "event", "from a JSON5 config")
        with pytest.raises(TelemetryError, match="cannot open the Zenoh session"):
            ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf2")
    bad = tmp_path / "bad.json5"
    bad.write_text("{mode: ")
    with pytest.raises(TelemetryError, match="invalid Zenoh configuration"):
        TelemetryConfig.from_file(bad).open_session()


def test_subscriber_process_receives_every_sample_in_order(port, flight, tmp_path):
    out = tmp_path / "received.jsonl"
    with ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1") as pub:
        child = subprocess.Popen([sys.executable, str(PROC), str(port), str(out), "60", str(len(flight.ticks))],
                                 cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env={**os.environ, "PYTHONPATH": str(ROOT)})
        try:
            assert child.stdout.readline().strip() == "READY"
            assert pub.wait_for_subscriber(10.0, "tick")
            assert pub.wait_for_subscriber(10.0, "event")
            pub.publish_flight(flight.flight)
            ev = iter(flight.events)
            nxt = next(ev)
            for k, s in enumerate(flight.ticks):
                while nxt is not None and nxt.t_s <= s.t_s:
                    pub.publish_event(nxt)
                    nxt = next(ev, None)
                pub.publish_tick(s)
                if k % 100 == 0:
                    pub.publish_link(flight.links[k // 100])
                if k % 200 == 0:
                    time.sleep(0.002)  # a little pacing; the queue absorbs the rest
            while nxt is not None:
                pub.publish_event(nxt)
                nxt = next(ev, None)
            assert pub.flush(30.0)
            assert child.wait(60) == 0, child.stderr.read()
            stats = pub.stats()
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
    assert stats.dropped == 0
    assert stats.errors == 0
    assert stats.handled == len(flight.ticks) + len(flight.events) + 20 + 1
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert lines[-1] == {"kind": "bad", "errors": []}
    ticks = [x["value"] for x in lines if x["kind"] == "tick"]
    assert [t["tick"] for t in ticks] == list(range(len(flight.ticks))) == list(range(2000))
    fields = {f.name for f in dataclasses.fields(TickSample)}
    assert set(ticks[0]) == fields
    for got, sent in zip(ticks, flight.ticks, strict=True):  # lossless: float64 on the wire
        for name in ("t_s", "p_W", "roll_r", "thrust16", "u", "saturated", "phase", "fault"):
            want = getattr(sent, name)
            assert (tuple(got[name]) if isinstance(want, tuple) else got[name]) == want
    events = [x["value"] for x in lines if x["kind"] == "event"]
    assert [(e["t_s"], e["kind"], e["message"]) for e in events] == [(e.t_s, e.kind, e.message) for e in flight.events]
    links = [x["value"] for x in lines if x["kind"] == "link"]
    assert [x["frames_in"] for x in links] == [x.frames_in for x in flight.links]
    assert links[0]["rtt_s"] is None
    assert links[1]["rtt_s"] == pytest.approx(0.0021)
    flights = [x["value"] for x in lines if x["kind"] == "flight"]
    assert len(flights) == 1
    assert flights[0]["mission"] == "paper-table-1"
    assert flights[0]["eps_c"] == flight.flight.eps_c


def test_late_subscriber_gets_the_flight_description_by_query(port, flight):
    with ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1") as pub:
        pub.publish_flight(flight.flight)
        assert pub.flush(5.0)
        with BusSubscriber(TelemetryConfig.loopback_subscriber(port)) as sub:
            got = sub.request_flights(timeout_s=5.0)
    assert [m.vehicle_id for m in got] == ["cf1"]
    assert got[0].value == flight.flight


def test_garbage_on_the_bus_is_counted_not_fatal(port, flight):
    from gcs.telemetry.config import loopback_endpoint

    sub_port = free_port()
    sub_conf = TelemetryConfig(listen=(loopback_endpoint(sub_port),), connect=(loopback_endpoint(port),))
    with ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1") as pub, BusSubscriber(sub_conf) as sub:
        assert pub.wait_for_subscriber(5.0)
        with TelemetryConfig.loopback_subscriber(sub_port).open_session() as rogue:  # peers do not relay
            rogue.put(bus.key("cf1", "tick"), b"not a tick")
            rogue.put(bus.key("cf1", "event"), b"{}")
            rogue.put("flatgcs/v1/cf1/other", b"x")  # not a bus key: also counted
            # wait for the three to arrive (another session: no order with pub's tick), not a fixed 0.3 s
            deadline = time.monotonic() + 10.0
            while sub.bad_payloads < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
        pub.publish_tick(flight.ticks[0])
        assert pub.flush(5.0)
        m = sub.get(5.0)
        while m is not None and m.kind != "tick":
            m = sub.get(5.0)
        assert m is not None
        assert m.value.tick == 0
        assert sub.bad_payloads == 3
        assert "kind" in sub.last_error or "key" in sub.last_error
