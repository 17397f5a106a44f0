"""Flying a vehicle that is not the model (run by hand: python tests/benchmarks/bench_mismatch.py [SECTION ...]).

Sections (all by default):
- baseline: the matched flight with Loco over seeds 0-9 without the estimate (the table's Loco ratios).
- table: the ground station's vehicle.mass_kg matched / +-5 % / +-10 % against the emulator's 31.66 g; truth IAE
  with perfect sensing (thrust-scale estimate on, and off = `flight.thrust_scale: model`, side by side) and with
  Loco over seeds 0-9 (estimate on: median and worst; off: seed 0). The "off" flights have the tracking-error
  monitor opened to 99 m so they fly to the end as before this change. The bounds (tilt <= eps_c,
  T_r <= T_limit, |u| <= U) are checked in every flight.
- profiles: the emulator's cf21plus vehicle with the ground station on the paper-2017 curve; and a paper-2017
  vehicle on a LiPo that sags through the flight without battery compensation; estimate on and off.
- convergence: time for the estimate to settle within 1 % of the true scale (and stay) after the take-off of a
  floor start, after the start of an airborne flight, and after a step in mass mid-flight.

Lockstep flights are deterministic per seed, so one run of each is the figure. Each flight is `gcs fly` in this
process (the CLI's own function); for the convergence section a listener is added to the flight's sinks (the
same TickSample stream that goes to Zenoh and Rerun) to read the estimate at every tick.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import gcs.runtime.fly as fly_mod
from gcs.errors import GcsError

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "missions" / "paper.yaml"
FLOOR = ROOT / "missions" / "floor-start.yaml"
SIM_MASS = 0.03166
MASSES = (("matched", 0.03166), ("5 % light", 0.0300), ("5 % heavy", 0.0333), ("10 % light", 0.0285),
          ("10 % heavy", 0.0348))


@dataclasses.dataclass
class _Stats:
    ticks: int = 0


class Capture:
    """A flight sink that keeps (flight time, phase, thrust-scale estimate) of every tick."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, str, float | None]] = []
        self.vehicle_time: list[float] = []

    def publish_flight(self, _f: Any) -> None: ...
    def publish_event(self, _e: Any) -> None: ...
    def publish_link(self, _s: Any) -> None: ...

    def publish_tick(self, s: Any) -> None:
        self.rows.append((s.t_s, s.phase, s.thrust_scale))
        self.vehicle_time.append(s.vehicle_time_s)

    def close(self) -> None: ...

    def stats(self) -> _Stats:
        return _Stats(len(self.rows))


_REAL_OPEN_SINKS = fly_mod.open_sinks


def _with_capture(capture: Capture) -> Any:
    """open_sinks that also hands every tick to capture (installed for one flight, then restored)."""
    def open_sinks(request: Any, folder: Path, progress: Any) -> Any:
        sinks = _REAL_OPEN_SINKS(request, folder, progress)
        sinks._add("capture", capture)
        return sinks

    return open_sinks


def mission(tmp: Path, name: str, src: Path = PAPER, mass_kg: float = SIM_MASS, thrust_scale: str = "estimate",
            max_err: float = 0.5, extra_vehicle: str = "") -> Path:
    text = src.read_text().replace("mass_kg: 0.03166", f"mass_kg: {mass_kg}" + extra_vehicle)
    if mass_kg > SIM_MASS:  # (4): T_limit no more than the curve's full thrust at that mass (U is the same: (48) is
        # not active for the paper mission, its thrust bound is 11.2 m/s^2)
        t_limit = math.floor(2018 * SIM_MASS / mass_kg) / 100
        text = text.replace("thrust_limit_m_s2: 20.18", f"thrust_limit_m_s2: {t_limit}")
    hover = "\nflight:\n  hover_s: "
    i = text.index(hover)
    j = text.index("\n", i + len(hover))
    text = text[:j] + f"\n  thrust_scale: {thrust_scale}\n  max_position_error_m: {max_err}" + text[j:]
    path = tmp / f"{name}.yaml"
    path.write_text(text)
    return path


def fly(tmp: Path, path: Path, tag: str, *, perfect: bool = True, seed: int = 0, link: str | None = None,
        capture: bool = False) -> tuple[dict[str, Any], Capture | None]:
    cap = Capture() if capture else None
    out = tmp / f"out-{tag}"
    req = fly_mod.FlyRequest(mission_path=path, out_dir=out, seed=seed, sensing="perfect" if perfect else "loco",
                             link_url=link, telemetry=False)
    fly_mod.open_sinks = _with_capture(cap) if cap is not None else _REAL_OPEN_SINKS
    try:
        fly_mod.fly(req, progress=lambda _line: None)
    except GcsError as exc:
        print(f"  {tag}: error: {exc}")
    finally:
        fly_mod.open_sinks = _REAL_OPEN_SINKS
    return json.loads((out / "summary.json").read_text()), cap


def bounds_ok(s: dict[str, Any]) -> bool:
    g = s["guarantees"]
    return g["within_eps_c"] is True and g["within_thrust_limit"] is True and g["within_U"] is True


def fmt(v: float | None) -> str:
    return "null" if v is None else f"{v:.3f}"


def section_table(tmp: Path) -> None:
    print("## IAE against truth, ground station mass vs the emulator's 31.66 g (paper mission)")
    print("| ground station mass | s true | perfect, estimate | perfect, model | Loco 0-9 estimate median / worst "
          "| Loco seed 0 model | s_hat (perfect) | bounds held | verdicts (estimate) |")
    print("|---|---|---|---|---|---|---|---|---|")
    matched = {}
    all_ok = True
    for label, m in MASSES:
        s_true = m / SIM_MASS
        est, _ = fly(tmp, mission(tmp, f"e{m}", mass_kg=m), f"pe{m}")
        mod, _ = fly(tmp, mission(tmp, f"m{m}", mass_kg=m, thrust_scale="model", max_err=99.0), f"pm{m}")
        loco = [fly(tmp, mission(tmp, f"e{m}", mass_kg=m), f"le{m}-{k}", perfect=False, seed=k)[0] for k in range(10)]
        lmod, _ = fly(tmp, mission(tmp, f"m{m}", mass_kg=m, thrust_scale="model", max_err=99.0), f"lm{m}",
                      perfect=False, seed=0)
        li = [s["iae_truth"] for s in loco]
        ok = all(bounds_ok(s) for s in (est, mod, lmod, *loco))
        all_ok &= ok
        verdicts = sum(1 for s in (est, *loco) if s["completed"])
        if label == "matched":
            matched = {"perfect": est["iae_truth"], "loco": statistics.median(li)}
        print(f"| {label} ({m * 1000:.2f} g) | {s_true:.3f} | {fmt(est['iae_truth'])} | {fmt(mod['iae_truth'])} "
              f"| {statistics.median(li):.3f} / {max(li):.3f} | {fmt(lmod['iae_truth'])} "
              f"| {fmt(est['thrust_scale']['final'])} | {'yes' if ok else 'NO'} | {verdicts}/11 completed |")
        if label.startswith("10 %"):
            print(f"|   ratio to matched | | {est['iae_truth'] / matched['perfect']:.2f}x | | "
                  f"{statistics.median(li) / matched['loco']:.2f}x / {max(li) / matched['loco']:.2f}x | | | | |")
    print(f"bounds held in every flight: {all_ok}")


def section_baseline(tmp: Path) -> None:
    """The matched flight's Loco spread without the estimate, for the ratios of the table."""
    li = [fly(tmp, mission(tmp, "mb", thrust_scale="model", max_err=99.0), f"mb-{k}", perfect=False, seed=k)[0]
          ["iae_truth"] for k in range(10)]
    print(f"matched, Loco seeds 0-9, estimate off (flight.thrust_scale: model): truth IAE median "
          f"{statistics.median(li):.3f}, worst {max(li):.3f}")


def section_profiles(tmp: Path) -> None:
    print("## Emulator profiles (ground station on the paper-2017 curve, 31.66 g)")
    cases = (("cf21plus vehicle", "sitl?vehicle=cf21plus"),
             ("paper-2017 on a sagging LiPo, no compensation", "sitl?battery=lipo&battery_compensation=off"))
    print("| vehicle | perfect, estimate | perfect, model | Loco seed 0, estimate | Loco seed 0, model | s_hat range "
          "(perfect) | bounds | verdict (perfect, estimate / model) |")
    print("|---|---|---|---|---|---|---|---|")
    for label, url in cases:
        try:
            e, _ = fly(tmp, mission(tmp, "pe"), f"pe-{label[:4]}", link=url)
            m, _ = fly(tmp, mission(tmp, "pm", thrust_scale="model", max_err=99.0), f"pm-{label[:4]}", link=url)
            el, _ = fly(tmp, mission(tmp, "pe"), f"le-{label[:4]}", link=url, perfect=False)
            ml, _ = fly(tmp, mission(tmp, "pm", thrust_scale="model", max_err=99.0), f"lm-{label[:4]}", link=url,
                        perfect=False)
        except (KeyError, FileNotFoundError) as exc:
            print(f"| {label} | not measured: {exc!r} | | | | | | |")
            continue
        rng = e["thrust_scale"]["range"]
        ok = all(bounds_ok(s) for s in (e, m, el, ml))
        print(f"| {label} | {fmt(e['iae_truth'])} | {fmt(m['iae_truth'])} | {fmt(el['iae_truth'])} "
              f"| {fmt(ml['iae_truth'])} | {rng[0]:.3f}..{rng[1]:.3f} | {'yes' if ok else 'NO'} "
              f"| {e['exit_reason']} / {m['exit_reason']} |")


def settle_time(rows: list[tuple[float, str, float | None]], s_true: float, t_from: float, tol: float = 0.01
                ) -> float | None:
    """Flight time from t_from until the estimate is within tol of s_true at every later airborne tick."""
    after = [(t, s) for t, ph, s in rows if t >= t_from and s is not None and ph in ("takeoff", "settle", "track",
                                                                                    "hover")]
    if not after:
        return None
    last_out = None
    for t, s in after:
        if abs(s - s_true) > tol * s_true:
            last_out = t
    if last_out is None:
        return after[0][0] - t_from
    return None if last_out >= after[-1][0] else last_out - t_from + 0.01


def settle_times(rows: list[tuple[float, str, float | None]], s_true: float, t_from: float) -> str:
    return ", ".join(f"within {tol * 100:g} % after {fmt(settle_time(rows, s_true, t_from, tol))} s"
                     for tol in (0.01, 0.02, 0.05))


def section_convergence(tmp: Path) -> None:
    print("## Convergence of the estimate to within 1 / 2 / 5 % of the true scale, staying there to the landing "
          "(perfect sensing / Loco seed 0)")
    m = 0.0285  # ground station 10 % light: s = 0.900
    s_true = m / SIM_MASS
    for perfect in (True, False):
        sense = "perfect" if perfect else "Loco seed 0"
        s, cap = fly(tmp, mission(tmp, "floor", src=FLOOR, mass_kg=m), f"cf{perfect}", perfect=perfect, capture=True)
        lift = next((t for t, ph, est in cap.rows if est is not None), None)  # first tick the estimate learned
        t0 = lift if lift is not None else 0.0
        print(f"- floor start, ground station 10 % light ({sense}): estimate from t = {fmt(lift)} s (take-off ramp,"
              f" then the filter from 0.2 m up), {settle_times(cap.rows, s_true, t0)} after that; valid at "
              f"{fmt(s['thrust_scale']['valid_at_s'])} s; truth IAE {fmt(s['iae_truth'])}; verdict {s['exit_reason']}")
        s, cap = fly(tmp, mission(tmp, "air", mass_kg=m), f"ca{perfect}", perfect=perfect, capture=True)
        print(f"- airborne start, ground station 10 % light ({sense}): {settle_times(cap.rows, s_true, 0.0)} of "
              f"tracking; valid at {fmt(s['thrust_scale']['valid_at_s'])} s")
        # a payload of 3 g (about 9.5 %) picked up at vehicle time 8 s (flight time about 7.5 s)
        step_t, dkg = 8.0, 0.003
        s, cap = fly(tmp, mission(tmp, "step"), f"cs{perfect}", perfect=perfect, capture=True,
                     link=f"sitl?mass_step={step_t},{dkg}")
        if s.get("exit_code") == 1 and "error" in str(s.get("exit_reason")):
            print(f"- mass step: not measured ({s['exit_reason']})")
            continue
        s_after = SIM_MASS / (SIM_MASS + dkg)
        k = next(i for i, tv in enumerate(cap.vehicle_time) if tv >= step_t)
        t_step = cap.rows[k][0]  # the flight time of the first state after the step
        print(f"- mass step +{dkg * 1000:.0f} g at vehicle time {step_t:g} s = flight time {t_step:.2f} s ({sense}): "
              f"s 1.000 -> {s_after:.3f}, {settle_times(cap.rows, s_after, t_step)} after the step; truth IAE "
              f"{fmt(s['iae_truth'])}; verdict {s['exit_reason']}")


def main() -> None:
    wanted = sys.argv[1:] or ["table", "baseline", "profiles", "convergence"]
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start (other sessions "
          "share it; lockstep figures do not depend on load)")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for name in wanted:
            sections = {"table": section_table, "baseline": section_baseline, "profiles": section_profiles,
                        "convergence": section_convergence}
            sections[name](tmp)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
