"""Figures per vehicle profile and of the firmware parity (run by hand, not collected by pytest):

    .venv/bin/python tests/benchmarks/bench_vehicle_profiles.py [--seeds 5] [--skip-flights]

1. Golden vectors (tests/data/firmware-pid-golden.json, crazyflie-firmware 2a18fc29): cases and ticks
   compared, max |emulator - firmware| per output.
2. Still-vehicle Loco precision at the default 0.15 m range noise: 3D RMS and R95 over seeds (30 s each,
   after 2 s), against the firmware kalman core's 5.4 cm.
3. Per profile (perfect sensing): 5 deg roll step (10-90 % rise, overshoot, settling to 5 % and 2 %) and the
   hover thrust16 of the profile's mapping.
4. Per profile: the paper mission's IAE (truth, section 5.3) over Loco seeds, with the ground station's
   model matched to the vehicle and with it still assuming paper-2017. Real `gcs fly` runs (lockstep).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "firmware_sim"))

from fsim_helpers import still_loco_errors  # noqa: E402
from golden_replay import differences, load  # noqa: E402
from step_response import roll_step  # noqa: E402

from firmware_sim.params import SimConfig  # noqa: E402
from firmware_sim.profiles import vehicle_params  # noqa: E402
from firmware_sim.vehicle import Vehicle  # noqa: E402
from protocols.setpoint import FirmwareSetpoint  # noqa: E402
from protocols.vehicle_profiles import get_profile  # noqa: E402

MISSIONS = {"paper-2017": "missions/paper.yaml", "cf21plus": "missions/paper-cf21plus.yaml"}


def golden() -> None:
    data = load()
    n_exec = sum(len(c["outputs"]["tick"]) for c in data["cases"])
    print(f"golden vectors: {len(data['cases'])} cases, {sum(c['n_ticks'] for c in data['cases'])} ticks "
          f"({n_exec} controller runs) compared")
    for name, w in differences(data).items():
        print(f"  {name:15s} max |diff| {w['max']:g} counts")


def still_loco(seeds: int) -> None:
    rms, r95 = [], []
    for seed in range(seeds):
        n = still_loco_errors(seed, settle_s=2.0, samples=3000)
        rms.append(math.sqrt((n**2).mean()))
        r95.append(float(np.percentile(n, 95)))
    print(f"Loco still vehicle, 0.15 m ranges, seeds 0-{seeds - 1}: 3D RMS median {100 * np.median(rms):.2f} cm "
          f"(each {np.round(100 * np.array(rms), 2).tolist()}; firmware core 5.4 cm: "
          f"{100 * (np.median(rms) / 0.054 - 1):+.1f} %), R95 median {100 * np.median(r95):.2f} cm")


def roll_step_line(profile: str) -> str:
    vp = vehicle_params(profile)
    h = get_profile(profile).curve(vp.mass_kg).hover_thrust16
    v = Vehicle(SimConfig(vehicle=vp, sensing="perfect", start="airborne", start_position_m=(0.0, 0.0, 50.0)),
                np.random.default_rng(0))
    v.submit_setpoint(FirmwareSetpoint(0.0, 0.0, 0.0, 0))
    v.step(10)
    f = roll_step(v, h)
    return (f"roll step 5 deg: rise {1000 * f.rise_s:.0f} ms, overshoot {f.overshoot_pct:.2f} %, settling "
            f"5 % {f.settle_5pct_s:.2f} s / 2 % {f.settle_2pct_s:.2f} s; hover thrust16 {h}")


def iae(mission: str, seed: int, link: str | None) -> float | None:
    with tempfile.TemporaryDirectory() as tmp:
        args = [sys.executable, "-m", "gcs.cli", "fly", mission, "--out", tmp, "--seed", str(seed)]
        if link:
            args += ["--link", link]
        proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
        try:
            s = json.loads((Path(tmp) / "summary.json").read_text())
        except OSError:
            print(f"    {mission} seed {seed} {link}: no summary ({proc.stderr.strip()[-200:]})")
            return None
        return s.get("iae_truth") if s.get("completed") else None


def flights(seeds: int) -> None:
    for profile in ("paper-2017", "cf21plus"):
        cases = {"matched": (MISSIONS[profile], f"sitl?vehicle={profile}"),
                 "gcs assumes paper-2017": (MISSIONS["paper-2017"], f"sitl?vehicle={profile}")}
        for label, (mission, link) in cases.items():
            vals = [iae(mission, s, link) for s in range(seeds)]
            ok = [v for v in vals if v is not None]
            med = f"{np.median(ok):.3f}" if ok else "n/a"
            print(f"  {profile:10s} {label:24s} IAE truth median {med} m s over seeds 0-{seeds - 1} "
                  f"(each {[None if v is None else round(v, 3) for v in vals]})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--skip-flights", action="store_true")
    a = ap.parse_args()
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    golden()
    still_loco(a.seeds)
    for profile in ("paper-2017", "cf21plus"):
        print(f"{profile}: {roll_step_line(profile)}")
    if not a.skip_flights:
        print("paper mission (Loco, lockstep), IAE of the true position (section 5.3):")
        flights(a.seeds)


if __name__ == "__main__":
    main()
