"""Telemetry test fixtures: free loopback ports and the synthetic paper flight."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent.parent / "dashboard"))
sys.path.insert(0, str(Path(__file__).parent))

from net_ports import free_port
from synthetic_flight import SyntheticFlight, make_flight


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture(scope="session")
def flight() -> SyntheticFlight:
    return make_flight()
