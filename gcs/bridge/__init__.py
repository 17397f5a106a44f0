"""Bridges from the ground station's MAVLink to vehicles that speak something else (docs/radio.md)."""
