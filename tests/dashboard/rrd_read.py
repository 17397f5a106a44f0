"""Read a .rrd back with rerun's RrdReader."""

from __future__ import annotations

from collections import Counter
from pathlib import Path


def rrd_rows(path: Path) -> Counter:
    """Rows per entity path of a .rrd file (rerun's RrdReader), without the recording properties."""
    from rerun.chunk import RrdReader

    rows: Counter = Counter()
    for chunk in RrdReader(str(path)).stream().collect().stream():
        rows[str(chunk.entity_path)] += chunk.num_rows
    rows.pop("/__properties", None)
    return rows
