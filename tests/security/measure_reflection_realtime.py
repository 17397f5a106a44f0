"""The issue's reflection scenario in real time (not a test: prints one JSON line of figures).

    python tests/security/measure_reflection_realtime.py [COUNT] [PACE_S]

A signed real-time flight of tests/faults/short-hop.yaml against the emulator; once it tracks, a
process without the key (tests/security/reflector.py) sends COUNT (default 1000) of the vehicle's own
frames from the live flight.tlog back to the vehicle, PACE_S (default 0.001) apart. Prints the exit,
what reached the attacker, what the vehicle refused and what the ground station lost.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.faults.fault_helpers import make_key, start_fly, summary, wait_for_phase  # noqa: E402
from tests.processes import start_emulator_udp, stop_with_stats  # noqa: E402


def main(count: int = 1000, pace_s: float = 0.001) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        key = make_key(tmp)
        emu, port = start_emulator_udp("--mode", "realtime", "--start", "airborne", "--start-position", "0,0,0",
                                       "--floor-z", "-1", "--key-file", str(key))
        out = tmp / "f"
        try:
            fly = start_fly("tests/faults/short-hop.yaml", out, "--link", f"udp://127.0.0.1:{port}", "--key", str(key))
            wait_for_phase(out, "track", proc=fly)
            r = subprocess.run([sys.executable, "-m", "tests.security.reflector", str(out / "flight.tlog"),
                                "127.0.0.1", str(port), "1", "1", str(count), str(pace_s)],
                               cwd=ROOT, capture_output=True, text=True, check=True)
            fly.communicate(timeout=180)
        finally:
            stats = stop_with_stats(emu) or {}
        s = summary(out)
        return {"exit_code": fly.returncode, "exit_reason": s["exit_reason"], "reflected": json.loads(r.stdout),
                "vehicle_own_id_refused": stats.get("own_id_refused"), "vehicle_sig_refused": stats.get("sig_refused"),
                "gcs_frames_lost": s["link_stats"]["frames_lost"], "iae": s["iae"]}


if __name__ == "__main__":
    args = sys.argv[1:]
    print(json.dumps(main(int(args[0]) if args else 1000, float(args[1]) if len(args) > 1 else 0.001)))
