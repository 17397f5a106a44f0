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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gcs", description="Flat-trajectory ground station for nano quadcopters")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan a mission offline, verify it densely and design the tracker bounds")
    p.add_argument("mission", type=Path, help="mission file (YAML, docs/mission-file.md)")
    p.add_argument("--out", type=Path, default=None, help="write the plan as JSON (docs/plan-file.md)")
    p.add_argument("--mode", choices=("certified", "sampled"), default=None, help="override spline.constraint_mode")
    p.set_defaults(func=cmd_plan)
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
