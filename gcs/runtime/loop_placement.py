"""Where a real-time fleet runs: the ground station on a CPU of its own, its emulators on the others.

`gcs fly FLEET.yaml --realtime --loop-cpu N`: every thread of the ground station started for the flight
(the vehicles' threads, their record writers, the loops' one thread, gcs/runtime/tick_scheduler.py) runs on
CPU N, and every emulator it starts runs on the other CPUs, as the vehicles' own processors would. Why:

- the loops' thread busy-waits between deadlines so that its core never goes idle (a core that idled ran the
  next tick three to four times slower on this machine), and eight emulators sharing that core preempt it;
- the ground station's other threads must share the loops' core, not the emulators': they take the one
  interpreter lock now and then, and one preempted by an emulator while it holds the lock holds the loops up
  for the emulator's time slice (the loops' thread alone on CPU N and the rest of the process beside the
  emulators: 3.6 to 24 ms of p99; all of the ground station on CPU N: 0.2 to 0.6 ms; docs/fleet-flight.md,
  "A core kept busy").

``check()`` says before anything starts whether the CPU can be had (one this process may use, and not its
only one) as a one-line error naming the fix. ``ground_station()`` is the context the fleet flies in (the
calling thread, and the threads it starts, on CPU N; restored after). ``emulators`` are the CPUs each
emulator is given (gcs/link/sitl.py ``SitlOptions.cpus``).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass

from gcs.errors import GcsError


class PlacementError(GcsError):
    """--loop-cpu cannot be had on this machine (exit code 2)."""

    exit_code = 2


@dataclass(frozen=True)
class LoopPlacement:
    cpu: int | None = None  # None: no placement (the operating system's choice)
    emulators: tuple[int, ...] | None = None  # the CPUs for the emulators (``of``: all this process had but cpu)

    @classmethod
    def of(cls, cpu: int | None) -> LoopPlacement:
        """The placement on ``cpu``, the emulators on the other CPUs this process may use now."""
        if cpu is None or not hasattr(os, "sched_getaffinity"):
            return cls(cpu)
        return cls(cpu, tuple(sorted(os.sched_getaffinity(0) - {cpu})))

    def check(self) -> None:
        if self.cpu is None:
            return
        if not hasattr(os, "sched_setaffinity"):
            raise PlacementError("--loop-cpu needs Linux (sched_setaffinity); drop --loop-cpu")
        allowed = os.sched_getaffinity(0)
        if self.cpu not in allowed:
            raise PlacementError(f"--loop-cpu {self.cpu}: this process may run on CPUs {sorted(allowed)} only; "
                                 "pick one of them")
        if len(allowed) < 2:
            raise PlacementError(f"--loop-cpu {self.cpu}: it is the only CPU this process may use, and the "
                                 "emulators need another; drop --loop-cpu")

    @contextlib.contextmanager
    def ground_station(self) -> Iterator[None]:
        """The calling thread, and every thread it starts meanwhile, on the ground station's CPU."""
        if self.cpu is None:
            yield
            return
        before = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {self.cpu})
        try:
            yield
        finally:
            os.sched_setaffinity(0, before)

    def as_dict(self) -> dict[str, object]:
        return {"cpu": self.cpu, "emulator_cpus": list(self.emulators) if self.emulators is not None else None}
