"""Telemetry figures for the closing note (run by hand, not collected by pytest):

    .venv/bin/python tests/benchmarks/bench_telemetry.py [--ticks 20000] [--loop-s 10] [--repeats 3]

1. Cost per loop tick on the loop's thread: ZenohPublisher.publish_tick, RerunDashboard.publish_tick
   and both (the hand-off to the background threads), median and p99 over individually timed calls
   (timer overhead subtracted), with a subscriber in another process and the .rrd written to a temp
   folder. Also the background threads' own cost per tick (encode + put; batched send_columns).
2. Loop jitter of a simulated 100 Hz loop on the wall clock (gcs.runtime.clock WallClock + Deadlines,
   the real tracker on the paper mission each tick): none, Zenoh, Zenoh + Rerun. Median, p99, max.
3. Zenoh end-to-end latency from publish_tick on the loop's thread to the callback of a subscriber
   in another process (CLOCK_MONOTONIC is system-wide), paced at 100 Hz and at 1 kHz.
HOME is pointed at a temp folder with rerun analytics disabled.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "dashboard"))

PROC = ROOT / "tests" / "telemetry" / "bus_subscriber_proc.py"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(xs: list[float] | np.ndarray, q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def fmt_us(xs: list[float]) -> str:
    return f"median {statistics.median(xs) * 1e6:7.2f} us  p99 {pct(xs, 99) * 1e6:7.2f} us  max {max(xs) * 1e6:8.1f} us"


def timer_overhead(n: int = 20000) -> float:
    pc = time.perf_counter
    d = []
    for _ in range(n):
        a = pc()
        d.append(pc() - a)
    return statistics.median(d)


class Child:
    """The subscriber process of tests/telemetry (writes what it received with receive times)."""

    def __init__(self, port: int, out: Path, timeout_s: float) -> None:
        self.out = out
        self.proc = subprocess.Popen([sys.executable, str(PROC), str(port), str(out), str(timeout_s)], cwd=ROOT,
                                     stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert self.proc.stdout.readline().strip() == "READY"

    def finish(self) -> list[dict]:
        self.proc.wait(120)
        return [json.loads(x) for x in self.out.read_text().splitlines()]

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def bench_publish_cost(ticks: list, tmp: Path, n: int) -> None:
    from gcs.dashboard.recorder import RerunDashboard
    from gcs.dashboard.target import SaveRrd
    from gcs.runtime.sample import FlightEvent
    from gcs.telemetry import TelemetryConfig
    from gcs.telemetry.zenoh_pub import ZenohPublisher
    from protocols import bus

    ov = timer_overhead()
    pc = time.perf_counter
    samples = [ticks[i % len(ticks)] for i in range(n)]
    print(f"1. cost per tick on the loop's thread ({n} ticks, timer overhead {ov * 1e9:.0f} ns subtracted)")
    for label in ("zenoh", "rerun", "zenoh+rerun"):
        port = free_port()
        sinks = []
        child = None
        if "zenoh" in label:
            pub = ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1")
            child = Child(port, tmp / f"rx-{label}.jsonl", 120)
            pub.wait_for_subscriber(10.0)
            pub.wait_for_subscriber(10.0, "event")
            sinks.append(pub)
        if "rerun" in label:
            sinks.append(RerunDashboard(SaveRrd(tmp / f"{label}.rrd"), "cf1"))
        cost = []
        for k, s in enumerate(samples):
            a = pc()
            for sk in sinks:
                sk.publish_tick(s)
            cost.append(pc() - a - ov)
            if k % 100 == 99:
                time.sleep(0.01)  # 100 ticks per 10 ms: 10 kHz bursts, the worker keeps up between them
        for sk in sinks:
            sk.publish_event(FlightEvent(0.0, "phase", "done"))
        stats = [sk.stats() for sk in sinks]
        t_close = pc()
        for sk in sinks:
            sk.close()
        t_close = pc() - t_close
        got = 0
        if child is not None:
            got = sum(1 for x in child.finish() if x["kind"] == "tick")
        drops = sum(st.dropped for st in stats)
        print(f"   {label:12s} {fmt_us(cost)}  dropped {drops}  received {got if child else '-'}"
              f"  close {t_close * 1e3:.0f} ms")
    # the background threads' own cost per tick
    payloads = [bus.encode_tick(s) for s in samples[:2000]]
    a = pc()
    for s in samples[:20000]:
        bus.encode_tick(s)
    enc = (pc() - a) / min(n, 20000)
    a = pc()
    for p in payloads:
        bus.decode_tick(p)
    dec = (pc() - a) / len(payloads)
    port = free_port()
    with ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1") as pub:
        child = Child(port, tmp / "rx-put.jsonl", 60)
        pub.wait_for_subscriber(10.0)
        put = pub._pubs["tick"].put  # the raw put, as the worker calls it
        d = []
        for p in payloads:
            a = pc()
            put(p)
            d.append(pc() - a - ov)
        pub._pubs["event"].put(bus.encode_event(FlightEvent(0.0, "phase", "done")))
        child.finish()
    print(f"   worker side: encode {enc * 1e6:.2f} us, decode {dec * 1e6:.2f} us, zenoh put (BLOCK) {fmt_us(d)}")
    board = RerunDashboard(SaveRrd(tmp / "flush.rrd"), "cf1", blocking=True, flush_period_s=1e9, max_rows=10**9)
    for s in samples:
        board.publish_tick(s)
    board._worker.wait_idle(60)
    a = pc()
    board._flush()
    fl = pc() - a
    board.close()
    print(f"   worker side: Rerun send_columns of {n} ticks x 15 entities: {fl * 1e3:.1f} ms"
          f" = {fl / n * 1e6:.1f} us/tick")


def simulated_loop(seconds: float, sinks: list, reference: object, tracker: object, state_seq: list) -> dict:
    from gcs.runtime.clock import Deadlines, WallClock
    from gcs.runtime.sample import TickSample
    from gcs.types import VehicleState

    clock = WallClock()
    rate = 100.0
    n = int(seconds * rate)
    dl = Deadlines(clock.now() + 0.05, rate)
    jitter, compute = [], []
    for k in range(n):
        clock.sleep_until(dl.deadline())
        j = clock.now() - dl.deadline()
        c0 = time.perf_counter()
        t = k / rate
        s0 = state_seq[k % len(state_seq)]
        ref = reference.sample(t)
        cmd = tracker.command(ref, VehicleState(t, s0.p_W, s0.v_W, s0.roll, s0.pitch, s0.yaw))
        sample = TickSample(
            tick=k, t_s=t, vehicle_time_s=t, phase="track", p_W=s0.p_W, v_W=s0.v_W, roll=s0.roll, pitch=s0.pitch,
            yaw=s0.yaw, p_ref_W=ref.p_W, v_ref_W=ref.v_W, a_ref_W=ref.a_W, eps_ref=s0.eps_ref, roll_r=cmd.roll_r,
            pitch_r=cmd.pitch_r, yaw_rate_r=cmd.yaw_rate_r, thrust_m_s2=cmd.thrust_m_s2, thrust16=cmd.thrust16,
            u=cmd.u, lam=cmd.lam, saturated=cmd.saturated, fault=cmd.fault, jitter_s=j, compute_s=0.0,
        )
        for sk in sinks:
            sk.publish_tick(sample)
        compute.append(time.perf_counter() - c0)
        jitter.append(j)
        dl.next(clock.now())
    return {"jitter": jitter, "compute": compute, "overruns": dl.overruns}


def bench_loop(ticks: list, tmp: Path, seconds: float, repeats: int) -> None:
    from gcs.control.reference import FlightReference
    from gcs.control.tracker import Tracker
    from gcs.dashboard.recorder import RerunDashboard
    from gcs.dashboard.target import SaveRrd
    from gcs.mission import load_mission
    from gcs.planning import plan_mission
    from gcs.runtime.sample import FlightEvent
    from gcs.telemetry import TelemetryConfig
    from gcs.telemetry.zenoh_pub import ZenohPublisher
    from protocols.thrust import ThrustCurve

    res = plan_mission(load_mission(ROOT / "missions" / "paper.yaml"))
    tracker = Tracker(res.design, ThrustCurve(res.mission.vehicle.mass_kg))
    reference = FlightReference(res.plan, res.mission.hover_s)
    print(f"2. simulated 100 Hz loop on the wall clock, {seconds:g} s x {repeats} runs per case"
          " (jitter = wake-up minus deadline; compute = reference + tracker + TickSample + publish)")
    for label in ("none", "zenoh", "zenoh+rerun", "none (again)"):
        runs = []
        for r in range(repeats):
            sinks, child = [], None
            if "zenoh" in label:
                port = free_port()
                pub = ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1")
                child = Child(port, tmp / f"loop-{r}.jsonl", 120)
                pub.wait_for_subscriber(10.0)
                pub.wait_for_subscriber(10.0, "event")
                sinks.append(pub)
            if "rerun" in label:
                sinks.append(RerunDashboard(SaveRrd(tmp / f"loop-{r}.rrd"), "cf1"))
            runs.append(simulated_loop(seconds, sinks, reference, tracker, ticks))
            for sk in sinks:
                sk.publish_event(FlightEvent(0.0, "phase", "done"))
                sk.close()
            if child is not None:
                child.finish()
        j = np.concatenate([x["jitter"] for x in runs])
        c = np.concatenate([x["compute"] for x in runs])
        print(f"   {label:13s} jitter median {np.median(j) * 1e6:6.1f} us  p99 {pct(j, 99) * 1e6:7.1f} us  max "
              f"{j.max() * 1e6:7.1f} us | compute median {np.median(c) * 1e6:6.1f} us  p99 {pct(c, 99) * 1e6:6.1f} us"
              f" | overruns {sum(x['overruns'] for x in runs)}")


def bench_latency(ticks: list, tmp: Path, n100: int, n1k: int) -> None:
    from dataclasses import replace

    from gcs.runtime.clock import Deadlines, WallClock
    from gcs.runtime.sample import FlightEvent
    from gcs.telemetry import TelemetryConfig
    from gcs.telemetry.zenoh_pub import ZenohPublisher

    print("3. Zenoh end-to-end latency, publish_tick on the loop's thread -> subscriber callback in another process,"
          " paced by WallClock + Deadlines as the loop is")
    for rate, n, direct in ((100.0, n100, False), (100.0, n100, True), (1000.0, n1k, False), (1000.0, n1k, True)):
        port = free_port()
        with ZenohPublisher(TelemetryConfig.loopback_publisher(port), "cf1") as pub:
            child = Child(port, tmp / f"lat-{rate:g}.jsonl", 120)
            try:
                pub.wait_for_subscriber(10.0)
                pub.wait_for_subscriber(10.0, "event")
                time.sleep(0.2)
                t_pub = []
                clock = WallClock()  # the loop's own pacing: sleep, then spin the last 0.5 ms
                dl = Deadlines(clock.now() + 0.01, rate)
                for k in range(n):
                    clock.sleep_until(dl.deadline())
                    s = replace(ticks[k % len(ticks)], tick=k)
                    dl.next(clock.now())
                    t_pub.append(time.monotonic_ns())
                    if direct:
                        pub._send(("tick", s))  # baseline: encode + put on the loop's thread, no hand-off
                    else:
                        pub.publish_tick(s)
                pub.flush(30)
                pub.publish_event(FlightEvent(0.0, "phase", "done"))
                pub.flush(10)
                rx = child.finish()
            finally:
                child.kill()
        t_rx = {x["value"]["tick"]: x["t_rx_ns"] for x in rx if x["kind"] == "tick"}
        lat = np.array([t_rx[k] - t_pub[k] for k in range(n) if k in t_rx]) / 1e9
        how = "direct put (baseline)" if direct else "publish_tick (queue)"
        print(f"   {how:22s} {rate:6.0f} Hz, {n} ticks: received {len(t_rx)},"
              f" latency median {np.median(lat) * 1e6:6.1f} us"
              f"  p99 {pct(lat, 99) * 1e6:7.1f} us  max {lat.max() * 1e6:8.1f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000, help="ticks for the publish-cost figures")
    ap.add_argument("--loop-s", type=float, default=10.0, help="seconds per simulated-loop run")
    ap.add_argument("--repeats", type=int, default=3, help="runs per simulated-loop case")
    ap.add_argument("--latency-ticks", type=int, default=1000, help="ticks at 100 Hz (x5 at 1 kHz)")
    ap.add_argument("--only", nargs="*", default=["cost", "loop", "latency"], help="cost | loop | latency")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        os.environ["HOME"] = str(tmp)
        from gcs.dashboard.target import rerun_binary

        subprocess.run([rerun_binary(), "analytics", "disable"], capture_output=True, check=False, timeout=60)
        from synthetic_flight import make_flight

        ticks = make_flight().ticks
        print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs")
        if "cost" in args.only:
            bench_publish_cost(ticks, tmp, args.ticks)
        if "loop" in args.only:
            bench_loop(ticks, tmp, args.loop_s, args.repeats)
        if "latency" in args.only:
            bench_latency(ticks, tmp, args.latency_ticks, 5 * args.latency_ticks)


if __name__ == "__main__":
    main()
