"""The `gcs` command line: argument parsing only; each command is a typed function elsewhere."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs.errors import GcsError


def cmd_plan(args: argparse.Namespace) -> int:
    """`gcs plan MISSION [--out plan.json]`: plan, verify, design; exit 0 only if verified."""
    from gcs.mission import load_mission
    from gcs.planning import plan_mission
    from gcs.planning.plan_file import write_plan
    from gcs.planning.report_text import format_report

    mission = load_mission(args.mission)
    if args.mode:
        from dataclasses import replace

        mission = replace(mission, spline=replace(mission.spline, constraint_mode=args.mode))
    result = plan_mission(mission)
    print(format_report(result))
    if args.out is not None:
        write_plan(result, args.out)
        print(f"plan written to {args.out}")
    return 0 if result.ok else 2


def cmd_fly(args: argparse.Namespace) -> int:
    """`gcs fly MISSION`: plan, connect, fly at the fixed rate, write the flight folder."""
    from gcs.runtime.fly import FlyRequest, fly

    request = FlyRequest(
        mission_path=args.mission, link_url=args.link, out_dir=args.out, seed=args.seed,
        sensing="perfect" if args.perfect_sensing else "loco", realtime=args.realtime,
        lockstep=args.lockstep,
    )
    return fly(request, progress=lambda line: print(line, flush=True))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gcs", description="Flat-trajectory ground station for nano quadcopters")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan a mission offline, verify it densely and design the tracker bounds")
    p.add_argument("mission", type=Path, help="mission file (YAML, docs/mission-file.md)")
    p.add_argument("--out", type=Path, default=None, help="write the plan as JSON (docs/plan-file.md)")
    p.add_argument("--mode", choices=("certified", "sampled"), default=None, help="override spline.constraint_mode")
    p.set_defaults(func=cmd_plan)
    f = sub.add_parser("fly", help="plan and fly a mission with the saturated tracker (default: the emulator)")
    f.add_argument("mission", type=Path, help="mission file (YAML, docs/mission-file.md)")
    f.add_argument("--link", default=None, help="link URL (default: the mission's link.url; docs/links.md)")
    f.add_argument("--out", type=Path, default=None, help="flight folder (default flights/<UTC time>-<mission>)")
    f.add_argument("--seed", type=int, default=0, help="emulator seed (sitl link)")
    f.add_argument("--perfect-sensing", action="store_true", help="emulator without Loco noise (sitl link)")
    f.add_argument("--realtime", action="store_true", help="run the emulator in real time instead of lockstep")
    f.add_argument("--lockstep", action="store_true", default=None,
                   help="the vehicle at --link is an emulator in lockstep mode")
    f.set_defaults(func=cmd_fly)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `gcs` console script; user errors print one line and exit non-zero."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except GcsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
