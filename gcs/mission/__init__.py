"""The mission: the validated model and its loader (docs/mission-file.md)."""

from gcs.mission.loader import load_mission, parse_mission
from gcs.mission.model import Mission

__all__ = ["Mission", "load_mission", "parse_mission"]
