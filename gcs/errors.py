"""Errors a user can cause. Each carries a one-line message naming the problem and the fix.

The CLI prints `error: <message>` and exits with `exit_code` (no traceback).
"""

from __future__ import annotations


class GcsError(Exception):
    """Base of the user-facing errors; exit code 1 unless a subclass says otherwise."""

    exit_code = 1


class MissionError(GcsError):
    """The mission file is malformed or invalid (exit code 2)."""

    exit_code = 2


class InfeasiblePlanError(GcsError):
    """The planner or the bound design cannot meet a constraint (exit code 2)."""

    exit_code = 2


class LinkError(GcsError):
    """No vehicle, a bad link URL, or a link that failed (exit code 3)."""

    exit_code = 3
