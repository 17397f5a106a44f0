"""links.jsonl: the loop's link statistics (about 1 Hz), so `gcs replay` shows the link as flown."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from gcs.runtime.sample import FlightEvent, LinkSample, TickSample


def link_line(sample: LinkSample) -> str:
    """One line of links.jsonl (without its newline): the LinkSample's fields, None as null."""
    return json.dumps(dataclasses.asdict(sample))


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

    def write(self, folder: Path) -> Path:
        """FOLDER/links.jsonl, rewritten whole (atomic replace), a line per sample kept (``link_line``).
        While flying, the checkpoints append to it instead (gcs/runtime/record_writer.py, JsonLinesTail)."""
        path = Path(folder) / "links.jsonl"
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("w") as f:
            for x in self.samples:
                f.write(link_line(x) + "\n")
        tmp.replace(path)
        return path
