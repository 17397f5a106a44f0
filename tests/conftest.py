"""Fixtures for every test directory: the machine shared between the suite's workers (tests/realtime_slot.py)."""

from __future__ import annotations

import pytest

from tests.realtime_slot import one_realtime_fleet, sharing_the_machine


def pytest_configure(config):
    config.addinivalue_line("markers", "realtime_fleet: the test flies a real-time fleet in its body; it has the "
                                       "machine to itself (tests/realtime_slot.py)")


@pytest.fixture(autouse=True)
def _machine(request):
    """Every test shares the machine, except a realtime_fleet test, which has it to itself."""
    if request.node.get_closest_marker("realtime_fleet") is not None:
        with one_realtime_fleet():
            yield
    else:
        with sharing_the_machine():
            yield
