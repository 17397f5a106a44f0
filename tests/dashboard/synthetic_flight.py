"""A realistic flight folder without `gcs fly`: the paper mission on the ideal closed-loop model.

simulate_closed_loop (30 ms attitude lag) flies the planned paper mission at 100 Hz; each command
tick becomes a TickSample (the state the tracker saw, its command and internals), and the same ticks
are written as a .tlog of pymavlink-encoded ATTITUDE / LOCAL_POSITION_NED (vehicle -> GCS) and
SET_ATTITUDE_TARGET (GCS -> vehicle) frames through protocols.vehicle_telemetry / protocols.setpoint,
with summary.json, plan.json and events.jsonl beside it: the folder layout of `gcs fly`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.control.ideal_model import simulate_closed_loop
from gcs.control.reference import FlightReference
from gcs.control.tracker import Tracker
from gcs.flatness import acc_vector, angle_bound
from gcs.mission import load_mission
from gcs.planning import plan_mission
from gcs.planning.plan_file import write_plan
from gcs.runtime.sample import FlightEvent, LinkSample, TickSample
from gcs.telemetry.flight import flight_description_from_result
from protocols.bus import FlightDescription
from protocols.frames import euler_zyx_to_quat_wxyz
from protocols.mavlink_dialect import new_codec
from protocols.setpoint import encode_attitude_target
from protocols.thrust import ThrustCurve
from protocols.vehicle_telemetry import attitude_fields, local_position_ned_fields

MISSION = Path(__file__).resolve().parents[2] / "missions" / "paper.yaml"
VEHICLE_ID = "cf1"
UNIX_T0_US = 1_800_000_000_000_000
BOOT_OFFSET_S = 3.0


@dataclass
class SyntheticFlight:
    ticks: list[TickSample]
    events: list[FlightEvent]
    links: list[LinkSample]
    flight: FlightDescription
    iae: float
    result: object  # PlanResult


def phase_at(t: float) -> str:
    return "track" if t < 15.0 else ("hover" if t < 20.0 else "done")


def make_flight(t_end_s: float = 20.0, tau_s: float = 0.030, seed: int = 7) -> SyntheticFlight:
    """The paper mission flown on the ideal model; ticks at 100 Hz from t = 0 to t_end_s."""
    res = plan_mission(load_mission(MISSION))
    tracker = Tracker(res.design, ThrustCurve(res.mission.vehicle.mass_kg))
    ref = FlightReference(res.plan, res.mission.hover_s)
    r = simulate_closed_loop(tracker, ref, tau_s=tau_s, t_end_s=t_end_s)
    rng = np.random.default_rng(seed)
    sub = (len(r.t_s) - 1) // len(r.t_cmd_s)
    g = res.design.g
    ticks = []
    for k, t in enumerate(r.t_cmd_s):
        i = k * sub
        rs = ref.sample(float(t))
        ticks.append(TickSample(
            tick=k, t_s=float(t), vehicle_time_s=float(t) + BOOT_OFFSET_S, phase=phase_at(float(t)),
            p_W=tuple(map(float, r.p_W[i])), v_W=tuple(map(float, r.v_W[i])),
            roll=float(r.attitude[i, 0]), pitch=float(r.attitude[i, 1]), yaw=float(r.attitude[i, 2]),
            p_ref_W=rs.p_W, v_ref_W=rs.v_W, a_ref_W=rs.a_W, eps_ref=angle_bound(*acc_vector(*rs.a_W, g)),
            roll_r=float(r.roll_r[k]), pitch_r=float(r.pitch_r[k]), yaw_rate_r=0.0,
            thrust_m_s2=float(r.thrust_r_m_s2[k]), thrust16=int(r.thrust16[k]),
            u=tuple(map(float, r.u[k])), lam=tuple(map(float, r.lam[k])),
            saturated=tuple(bool(b) for b in r.saturated[k]), fault=r.faults[k],
            jitter_s=float(abs(rng.normal(0.0, 2e-4))), compute_s=float(5e-5 + abs(rng.normal(0.0, 1e-5))),
        ))
    events = [FlightEvent(0.0, "phase", "track"), FlightEvent(15.0, "phase", "hover"),
              FlightEvent(7.5, "info", "halfway through the plan")]
    if t_end_s >= 20.0:
        events.append(FlightEvent(t_end_s, "phase", "done"))
    events.sort(key=lambda e: e.t_s)
    links = [LinkSample(t_s=float(s), frames_in=300 * (s + 1), frames_out=100 * (s + 1), frames_lost=s // 5,
                        bad_frames=0, rtt_s=None if s == 0 else 0.002 + 1e-4 * s, clock_offset_s=BOOT_OFFSET_S,
                        signing=False) for s in range(int(t_end_s))]
    return SyntheticFlight(ticks, events, links, flight_description_from_result(res, VEHICLE_ID), r.iae, res)


def write_tlog(path: Path, ticks: list[TickSample]) -> int:
    """ATTITUDE + LOCAL_POSITION_NED from the vehicle, then SET_ATTITUDE_TARGET from the GCS, per tick."""
    veh, gcs = new_codec(1, 1), new_codec(255, 190)
    n = 0
    with path.open("wb") as f:
        for s in ticks:
            us = UNIX_T0_US + round(s.t_s * 1e6) + round(s.jitter_s * 1e6)
            boot_ms = round(s.vehicle_time_s * 1000)
            a = attitude_fields(euler_zyx_to_quat_wxyz(s.roll, s.pitch, s.yaw), (0.0, 0.0, 0.0))
            lp = local_position_ned_fields(s.p_W, s.v_W)
            tgt = encode_attitude_target(s.roll_r, s.pitch_r, s.yaw, s.yaw_rate_r, s.thrust16)
            frames = (
                (us - 2000, veh.attitude_encode(boot_ms, *a).pack(veh)),
                (us - 1000, veh.local_position_ned_encode(boot_ms, *lp).pack(veh)),
                (us, gcs.set_attitude_target_encode(
                    round(s.t_s * 1000) & 0xFFFFFFFF, 1, 1, tgt.type_mask, list(tgt.q_wxyz_ned), 0.0, 0.0,
                    tgt.body_yaw_rate_rad_s, tgt.thrust01).pack(gcs)),
            )
            for ts, raw in frames:
                f.write(struct.pack(">Q", ts) + bytes(raw))
                n += 1
    return n


def write_flight_dir(folder: Path, fl: SyntheticFlight) -> Path:
    """The `gcs fly` folder layout: flight.tlog, summary.json, plan.json, events.jsonl, links.jsonl."""
    folder.mkdir(parents=True, exist_ok=True)
    write_tlog(folder / "flight.tlog", fl.ticks)
    write_plan(fl.result, folder / "plan.json")
    m = fl.result.mission
    summary = {
        "vehicle_id": VEHICLE_ID, "mission": m.name, "rate_hz": m.rate_hz, "t_first_s": fl.ticks[0].t_s,
        "hover_s": m.hover_s, "eps_d_deg": math.degrees(m.eps_d), "delta_g_m_s2": m.delta_g_m_s2,
        "mass_kg": m.vehicle.mass_kg, "clock": "wall", "ticks": len(fl.ticks), "iae": fl.iae,
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    (folder / "events.jsonl").write_text("".join(
        json.dumps({"t_s": e.t_s, "kind": e.kind, "message": e.message}) + "\n" for e in fl.events))
    (folder / "links.jsonl").write_text("".join(
        json.dumps({k: getattr(x, k) for k in x.__slots__}) + "\n" for x in fl.links))
    return folder
