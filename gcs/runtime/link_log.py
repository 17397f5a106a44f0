"""links.jsonl: the loop's link statistics (about 1 Hz), so `gcs replay` shows the link as flown."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from gcs.runtime.sample import FlightEvent, LinkSample, TickSample


class LinkLog:
    """A sink of the flight loop that keeps only the LinkSamples and writes them, one JSON object a line."""

    def __init__(self) -> None:
        self.samples: list[LinkSample] = []

    def publish_tick(self, sample: TickSample) -> None:
        """Ticks are in the tlog already."""

    def publish_event(self, event: FlightEvent) -> None:
        """Events go to events.jsonl."""

    def publish_link(self, link: LinkSample) -> None:
        """Keep one link sample (an append: microseconds)."""
        self.samples.append(link)

    def close(self) -> None:
        """Nothing to release."""

    def write(self, folder: Path, samples: list[LinkSample] | None = None) -> Path:
        """FOLDER/links.jsonl, rewritten whole (atomic replace); the LinkSample fields, None as null.
        samples: a copy taken earlier (a checkpoint written by another thread), else all kept so far."""
        path = Path(folder) / "links.jsonl"
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("w") as f:
            for x in (self.samples if samples is None else samples):
                f.write(json.dumps(dataclasses.asdict(x)) + "\n")
        tmp.replace(path)
        return path
