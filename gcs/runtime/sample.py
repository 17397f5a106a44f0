"""What the flight loop records and publishes once per tick (and the slower events and link stats).

These are the only things telemetry (Zenoh), dashboards (Rerun) and the flight record consume.
World z-up, SI units, paper angle conventions (docs/frames.md).
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]
Bool3 = tuple[bool, bool, bool]


@dataclass(frozen=True, slots=True)
class TickSample:
    """One tick of the fixed-rate loop."""

    tick: int  # loop tick index, from 0
    t_s: float  # flight time (0 = start of tracking the plan; negative during take-off)
    vehicle_time_s: float  # time_boot_ms / 1000 of the state used
    phase: str  # connect | preflight | unlock | takeoff | settle | track | hover | land | done | failsafe
    # state (vehicle estimate)
    p_W: Vec3  # m
    v_W: Vec3  # m/s
    roll: float  # rad
    pitch: float  # rad (positive = nose down)
    yaw: float  # rad
    # reference
    p_ref_W: Vec3  # m
    v_ref_W: Vec3  # m/s
    a_ref_W: Vec3  # m/s^2
    eps_ref: float  # rad, eq. (12) of the reference acceleration
    # command
    roll_r: float  # rad
    pitch_r: float  # rad
    yaw_rate_r: float  # rad/s
    thrust_m_s2: float  # T_r
    thrust16: int
    u: Vec3  # m/s^2, virtual inputs (40)
    lam: Vec3  # m/s^2, lambda_q (41)
    saturated: Bool3  # outer saturation of (40) active per axis
    fault: str | None  # tracker fault code, None when normal
    # loop timing
    jitter_s: float  # actual send time minus deadline (0 in lockstep)
    compute_s: float  # time spent in reference + tracker + encode this tick
    thrust16_clamped: bool = False  # T_r fell outside the 16-bit range and was clamped
    thrust_scale: float | None = None  # thrust-scale estimate the command used (None: not estimated)


@dataclass(frozen=True, slots=True)
class FlightEvent:
    """A phase change, a warning or a failure, with the flight time it happened."""

    t_s: float
    kind: str  # phase | info | warning | failsafe | error
    message: str


@dataclass(frozen=True, slots=True)
class LinkSample:
    """Link statistics, about once a second."""

    t_s: float
    frames_in: int
    frames_out: int
    frames_lost: int
    bad_frames: int
    rtt_s: float | None  # TIMESYNC round trip, None until measured
    clock_offset_s: float | None  # vehicle clock minus ground-station clock
    signing: bool  # MAVLink 2 signing on
