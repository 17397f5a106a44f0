"""`gcs dashboard --connect ENDPOINT` hears a ground station through a Zenoh router (a real `gcs router`
process): the ground station as `gcs fly --zenoh-connect ROUTER` opens it (a loopback peer that also connects
to the router), the dashboard's session exactly as `gcs dashboard --connect` builds it. Before, the dashboard
was a peer too, and a peer behind a router hears nothing from another peer with gossip scouting off."""

from __future__ import annotations

import json
import sys
import time

from net_ports import free_port

from gcs.dashboard.commands import bus_config
from gcs.runtime.sample import FlightEvent
from gcs.telemetry import TelemetryConfig
from gcs.telemetry.subscriber import BusSubscriber
from gcs.telemetry.zenoh_pub import ZenohPublisher
from tests.processes import start_ready, stop


def test_gcs_dashboard_connect_is_a_client_and_hears_a_flight_through_a_router_and_directly():
    router_proc, router = start_ready([sys.executable, "-m", "gcs.cli", "router", "--listen",
                                       f"tcp/127.0.0.1:{free_port()}"])
    try:
        assert json.loads(bus_config(None, [router], 7447).as_json5())["mode"] == "client"
        flight_ep = f"tcp/127.0.0.1:{free_port()}"
        ground = TelemetryConfig(listen=(flight_ep,), connect=(router,))  # gcs fly --zenoh-connect ROUTER
        with ZenohPublisher(ground, "cf7") as pub, \
                BusSubscriber(bus_config(None, [router], 7447)) as via_router, \
                BusSubscriber(bus_config(None, [flight_ep], 7447)) as direct:
            assert pub.wait_for_subscriber(10.0, kind="event")
            # a matching subscriber is one of the two: ping until both hear (the router's route can come later)
            heard: set[int] = set()
            deadline = time.monotonic() + 20.0
            while len(heard) < 2 and time.monotonic() < deadline:
                pub.publish_event(FlightEvent(-1.0, "info", "ping"))
                pub.flush(1.0)
                heard |= {i for i, sub in enumerate((via_router, direct)) if sub.get(0.2) is not None}
            assert heard == {0, 1}
            for k in range(20):
                pub.publish_event(FlightEvent(float(k), "info", f"event {k}"))
            assert pub.flush(10.0)
            for sub in (via_router, direct):
                got = []
                while len(got) < 20:
                    m = sub.get(10.0)
                    assert m is not None, f"after {len(got)} of the 20 events"
                    if m.value.message != "ping":  # pings still in flight come first: one publisher, in order
                        got.append(m)
                assert [(m.vehicle_id, m.kind, m.value.message) for m in got] == \
                    [("cf7", "event", f"event {k}") for k in range(20)]
    finally:
        assert stop(router_proc) == 143
