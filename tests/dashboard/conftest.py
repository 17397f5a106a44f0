"""Dashboard test fixtures: a HOME without rerun analytics, the synthetic paper flight and its folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from synthetic_flight import SyntheticFlight, make_flight, write_flight_dir


@pytest.fixture(scope="session")
def rerun_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """HOME in a temporary folder with rerun analytics disabled (for this process and children)."""
    home = tmp_path_factory.mktemp("home")
    old = os.environ.get("HOME")
    os.environ["HOME"] = str(home)
    from gcs.dashboard.target import rerun_binary

    subprocess.run([rerun_binary(), "analytics", "disable"], env={**os.environ, "HOME": str(home)},
                   capture_output=True, timeout=60, check=False)
    yield home
    if old is None:
        os.environ.pop("HOME", None)
    else:
        os.environ["HOME"] = old


@pytest.fixture(scope="session")
def flight() -> SyntheticFlight:
    return make_flight()


@pytest.fixture(scope="session")
def flight_folder(tmp_path_factory: pytest.TempPathFactory, flight: SyntheticFlight) -> Path:
    return write_flight_dir(tmp_path_factory.mktemp("flight") / "paper", flight)


@pytest.fixture(scope="session")
def live_rrd(rerun_home: Path, tmp_path_factory: pytest.TempPathFactory, flight: SyntheticFlight) -> Path:
    """The synthetic flight logged through the live RerunDashboard sink into a .rrd."""
    from gcs.dashboard.flight_dir import RecordedFlight, feed
    from gcs.dashboard.recorder import RerunDashboard
    from gcs.dashboard.target import SaveRrd

    path = tmp_path_factory.mktemp("live") / "flight.rrd"
    board = RerunDashboard(SaveRrd(path), "cf1", flight=flight.flight, blocking=True)
    feed(RecordedFlight(flight.ticks, flight.events, flight.links, flight.flight), board)
    assert board.stats().dropped == 0
    assert board.stats().errors == 0
    return path
