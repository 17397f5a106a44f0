"""The commander's setpoint rules and the supervisor's watchdog, in simulated time.

Setpoint rules (FW crtp_commander_rpyt.c), applied to every attitude setpoint received:
- raw thrust < 1000 -> 0; raw thrust > 60000 -> 60000;
- thrust lock: from boot the thrust is forced to 0 until one setpoint with thrust == 0 arrives;
- roll, pitch are angles [deg] (pitch in the legacy sign, nose up positive); yaw is a rate [deg/s].

Watchdog (FW commander.c / supervisor.c), only while flying (the last setpoint had thrust > 0):
- no setpoint for more than 0.5 s -> level out: roll = pitch = 0, yaw rate = 0, thrust kept;
  a new setpoint resumes normal flight;
- no setpoint for more than 2.0 s -> motors off and Locked; every setpoint is ignored until reboot.
  The supervisor decides this at 25 Hz (``supervisor_tick``), so the lock lands within 40 ms after 2 s.

Tumble check (FW supervisor.c, optional here): while flying, a body-z accelerometer reading below
0.5 g for 1 s (about 60 deg of tilt, or free fall) or below -0.2 g for 0.1 s locks the vehicle too.

Arming: the CF2 arms by itself at boot; a MAVLink disarm stops the motors until re-armed.
"""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple

from firmware_sim.params import CommanderParams
from protocols.setpoint import FirmwareSetpoint


class WatchdogStage(Enum):
    """What the watchdog is doing to the setpoint."""

    OK = "ok"
    LEVEL_OUT = "level_out"
    LOCKED = "locked"


class Active(NamedTuple):
    """The setpoint the controller uses this tick, after every rule."""

    roll_deg: float
    pitch_deg: float  # legacy sign: nose up positive
    yaw_rate_deg_s: float  # CCW positive
    thrust16: int


IDLE = Active(0.0, 0.0, 0.0, 0)


def apply_thrust_rules(raw_thrust16: int, params: CommanderParams) -> int:
    """The RPYT thrust floor and cap (without the lock)."""
    if raw_thrust16 < params.thrust_floor:
        return 0
    return min(raw_thrust16, params.thrust_cap)


class Commander:
    """Mutable commander + supervisor state of one boot of the firmware."""

    def __init__(self, params: CommanderParams) -> None:
        self.params = params
        self.thrust_locked = True  # boot: thrust forced to 0 until a zero-thrust setpoint
        self.locked = False  # supervisor Locked: reboot required
        self.armed = True  # CF2 arms automatically
        self._sp = IDLE
        self._t_last: float | None = None  # s: sim time of the last accepted setpoint
        self.received = 0  # setpoints seen
        self.ignored = 0  # setpoints ignored because Locked
        self.tumbled = False  # the lock came from the tumble check
        self._low_since: float | None = None  # s: since when acc z < tumble_acc_z_g
        self._neg_since: float | None = None  # s: since when acc z < tumble_neg_acc_z_g

    def receive(self, sp: FirmwareSetpoint, t_s: float) -> None:
        """A setpoint arrives at sim time t_s."""
        self.received += 1
        if self.locked:
            self.ignored += 1
            return
        thrust = apply_thrust_rules(sp.thrust16, self.params)
        if self.thrust_locked:
            if thrust == 0:
                self.thrust_locked = False
            thrust = 0
        self._sp = Active(sp.roll_deg, sp.pitch_deg, sp.yaw_rate_deg_s, thrust)
        self._t_last = t_s

    def flying(self) -> bool:
        """The last accepted setpoint asked for thrust."""
        return self._sp.thrust16 > 0

    def stage(self, t_s: float) -> WatchdogStage:
        """Watchdog stage at sim time t_s (LOCKED only once the supervisor has decided it)."""
        if self.locked:
            return WatchdogStage.LOCKED
        if self._t_last is not None and self.flying() and t_s - self._t_last > self.params.level_out_after_s:
            return WatchdogStage.LEVEL_OUT
        return WatchdogStage.OK

    def supervisor_tick(self, t_s: float, acc_z_g: float = 1.0) -> None:
        """The 25 Hz supervisor: lock after lock_after_s without a setpoint while flying (and the tumble check)."""
        p = self.params
        if p.tumble_check and not self.locked:
            flying = self.flying() and self.armed
            self._low_since = (self._low_since if self._low_since is not None else t_s) if (
                flying and acc_z_g < p.tumble_acc_z_g) else None
            self._neg_since = (self._neg_since if self._neg_since is not None else t_s) if (
                flying and acc_z_g < p.tumble_neg_acc_z_g) else None
            if (self._low_since is not None and t_s - self._low_since >= p.tumble_time_s) or (
                self._neg_since is not None and t_s - self._neg_since >= p.tumble_neg_time_s
            ):
                self.locked = self.tumbled = True
                return
        if (
            not self.locked
            and self._t_last is not None
            and self.flying()
            and t_s - self._t_last > self.params.lock_after_s
        ):
            self.locked = True

    def active(self, t_s: float) -> Active:
        """The setpoint for the controller at sim time t_s."""
        if self.locked or not self.armed:
            return IDLE
        sp = self._sp
        if self._t_last is not None and sp.thrust16 > 0 and t_s - self._t_last > self.params.level_out_after_s:
            return Active(0.0, 0.0, 0.0, sp.thrust16)
        return sp
