"""`gcs plan FLEET.yaml [--out DIR]`: plan the fleet together, print the report, write the plans."""

from __future__ import annotations

import argparse

from gcs.errors import GcsError


def cmd_plan_fleet(args: argparse.Namespace) -> int:
    """Exit codes as `gcs plan`: 0 certified and verified, 2 infeasible or a violation, 1 other user errors."""
    from gcs.link.fleet_budget import fleet_link_problems
    from gcs.mission.fleet import load_fleet
    from gcs.planning.fleet import plan_fleet
    from gcs.planning.fleet_output import format_fleet_report, write_fleet

    if args.mode not in (None, "certified"):
        raise GcsError(f"--mode {args.mode}: a fleet is planned in the certified mode only (separation for every "
                       "time); leave --mode out")
    out = args.out
    if out is not None and (not out.parent.is_dir() or (out.exists() and not out.is_dir())):
        raise GcsError(f"--out {out}: a fleet writes a folder (OUT/<id>/plan.json and OUT/fleet.json); give a folder "
                       "whose parent exists")
    fleet = load_fleet(args.mission)
    result = plan_fleet(fleet)
    print(format_fleet_report(result))
    for line in fleet_link_problems(fleet):
        print(f"WARNING: {line}")
    if out is not None:
        write_fleet(result, out)
        print(f"fleet plan written to {out}/fleet.json and {out}/<id>/plan.json ({len(fleet.vehicles)} vehicles)")
    return 0 if result.ok else 2
