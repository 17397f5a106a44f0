"""Shared fixtures of the tracker tests: the paper's Table 2 design and the default thrust curve."""

from __future__ import annotations

import pytest
from paper_design import PAPER_DESIGN

from gcs.control.design import Design
from gcs.control.tracker import Tracker
from protocols.thrust import ThrustCurve


@pytest.fixture(scope="session")
def design() -> Design:
    return PAPER_DESIGN


@pytest.fixture(scope="session")
def tracker() -> Tracker:
    return Tracker(PAPER_DESIGN, ThrustCurve())
