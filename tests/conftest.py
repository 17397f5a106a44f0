"""Fixtures for every test directory."""

from __future__ import annotations

import pytest

from tests.realtime_slot import one_realtime_fleet


@pytest.fixture
def realtime_machine():
    """The test flies a real-time fleet: it waits until no other worker flies one (tests/realtime_slot.py)."""
    with one_realtime_fleet():
        yield
