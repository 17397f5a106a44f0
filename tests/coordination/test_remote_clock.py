"""The distributed lockstep clock without a network: two FleetClocks, each with a RemoteParts, whose
published states are relayed to each other by a thread (what the Zenoh session does between processes).
Invariants over random fleets: no vehicle of either part passes time t before every vehicle of both parts
still flying has been stepped to t; the shared start flips at the same step in both parts; a dropped part
no longer holds the other back."""

from __future__ import annotations

import math
import threading

from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.coordination.remote_clock import RemoteParts
from gcs.coordination.wire import ClockState
from gcs.runtime.fleet_clock import FleetClock, SharedStart

DT = 0.01


class Relay:
    """Moves each part's next_local() to the other part's update(), as the bus would, until stopped."""

    def __init__(self, a: RemoteParts, b: RemoteParts) -> None:
        self.stop = threading.Event()
        self.threads = [threading.Thread(target=self._run, args=(src, dst), daemon=True)
                        for src, dst in ((a, b), (b, a))]
        for t in self.threads:
            t.start()

    def _run(self, src: RemoteParts, dst: RemoteParts) -> None:
        while not self.stop.is_set():
            c = src.next_local(0.02)
            if c is not None:
                dst.update(c)

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(2)


def _fly(parts: dict[str, list[str]], steps: dict[str, int], ready_at: dict[str, int]):
    remotes = {p: RemoteParts(p, [q for q in parts if q != p]) for p in parts}
    clocks = {p: FleetClock(vs, remote=remotes[p]) for p, vs in parts.items()}
    starts = {p: SharedStart(clocks[p], remote=remotes[p]) for p in parts}
    relay = Relay(*remotes.values())
    stepped: dict[str, float] = {v: 0.0 for vs in parts.values() for v in vs}
    done: set[str] = set()
    lock = threading.Lock()
    violations: list[tuple[str, float, dict]] = []
    flips: dict[str, float] = {}

    def vehicle(p: str, v: str) -> None:
        view, gate = clocks[p].view(v), starts[p].gate(v)
        for k in range(1, steps[v] + 1):
            t = round(k * DT, 9)
            with lock:
                stepped[v] = t
            view.sleep_until(t)
            with lock:  # past the barrier: everyone still flying was stepped to t
                behind = {u: s for u, s in stepped.items() if u not in done and s < t - 1e-12}
                if behind:
                    violations.append((v, t, behind))
            if k >= ready_at[v] and v not in flips and gate(view.now()):
                flips[v] = view.now()
        with lock:
            done.add(v)
        clocks[p].leave(v)

    threads = [threading.Thread(target=vehicle, args=(p, v)) for p, vs in parts.items() for v in vs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    relay.close()
    assert not any(t.is_alive() for t in threads), "the distributed barrier deadlocked"
    return violations, flips, starts


@settings(max_examples=12, deadline=None)
@given(st.integers(1, 3), st.integers(1, 3), st.data())
def test_no_vehicle_of_either_part_passes_another_still_flying_and_the_start_is_shared(na, nb, data):
    parts = {"pa": [f"a{i}" for i in range(na)], "pb": [f"b{i}" for i in range(nb)]}
    ids = [v for vs in parts.values() for v in vs]
    steps = {v: data.draw(st.integers(30, 60), label=f"steps {v}") for v in ids}
    ready_at = {v: data.draw(st.integers(1, 20), label=f"ready {v}") for v in ids}
    violations, flips, starts = _fly(parts, steps, ready_at)
    assert violations == []
    # every vehicle's gate opened at the one step after the last vehicle (of both parts) was ready
    t_start = round((max(ready_at.values()) + 1) * DT, 9)
    assert set(flips) == set(ids)
    assert all(math.isclose(t, t_start, abs_tol=1e-9) for t in flips.values()), flips
    assert starts["pa"].start_s == starts["pb"].start_s


def test_a_part_that_is_dropped_no_longer_holds_the_other_back():
    ra = RemoteParts("pa", ["pb"])
    clock = FleetClock(["a0"], remote=ra)
    view = clock.view("a0")
    ra.update(ClockState("pb", 0, 0.05, None, True))
    passed = threading.Event()

    def step() -> None:
        view.sleep_until(0.1)  # pb has published 0.05 only: this waits
        passed.set()

    t = threading.Thread(target=step)
    t.start()
    assert not passed.wait(0.2)
    assert clock.waits == 1
    assert ra.drop("pb") is True  # its liveliness token vanished
    t.join(5)
    assert passed.is_set()
    assert ra.drop("pb") is False  # already gone: not a second fault


def test_stale_and_repeated_clock_messages_change_nothing_and_an_ended_part_is_inactive():
    r = RemoteParts("pa", ["pb", "pc"])
    r.update(ClockState("pb", 3, 0.3, 0.1, True))
    r.update(ClockState("pb", 2, 0.9, None, True))  # older seq: ignored
    r.update(ClockState("pc", 0, 0.2, None, True))
    r.update(ClockState("zz", 9, 5.0, 0.0, True))  # not a part of this fleet
    assert r.floor() == 0.2
    assert not r.all_ready_before(1.0)  # pc not ready
    r.update(ClockState("pc", 1, math.inf, None, False))  # pc's vehicles all ended
    assert r.floor() == 0.3
    assert r.all_ready_before(0.2)
    assert not r.all_ready_before(0.1)  # ready at 0.1 is not before 0.1
    assert r.active() == {"pb"}


def test_local_states_are_coalesced_and_carry_floor_and_readiness_together():
    r = RemoteParts("pa", ["pb"])
    first = r.next_local(0.0)  # the initial state is announced once
    assert (first.floor_s, first.ready_s, first.active) == (0.0, None, True)
    assert r.next_local(0.0) is None
    r.local_floor(0.01, True)
    r.local_ready(0.01)
    r.local_floor(0.02, True)
    c = r.next_local(0.0)
    assert (c.floor_s, c.ready_s, c.active) == (0.02, 0.01, True)
    assert r.next_local(0.0) is None  # nothing new
    r.local_floor(0.02, True)  # unchanged: no new message
    assert r.next_local(0.0) is None
    r.local_floor(0.02, False)
    c2 = r.next_local(0.0)
    assert c2.seq > c.seq
    assert not c2.active
