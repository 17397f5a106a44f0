"""Fleet mission files the fleet tests derive from the ones in tests/fleet/data/."""

from __future__ import annotations

from pathlib import Path


def fault_fleet(source: Path, tmp_path: Path, policy: str, force_n: float) -> Path:
    """``source`` with ``fleet.on_vehicle_fault: policy`` and vehicle b2 (system id 12) pushed by a constant
    force_n newtons along x, enough for its tracking error to pass the monitor's 0.3 m."""
    text = source.read_text().replace("on_vehicle_fault: land_all", f"on_vehicle_fault: {policy}")
    text = text.replace("    system_id: 12\n", f"    system_id: 12\n    link: {{url: 'sitl?force={force_n:g},0,0'}}\n")
    path = tmp_path / f"{source.stem}-{policy}.yaml"
    path.write_text(text)
    return path
