"""Shared fixtures of the tracker tests: the paper's Table 2 design and the default thrust curve."""

from __future__ import annotations

import math

import pytest

from gcs.control.design import Design
from gcs.control.tracker import Tracker
from protocols.thrust import ThrustCurve

PAPER_DESIGN = Design(
    eps_c=math.radians(8.0),
    U=(0.7168, 0.7168, 2.597),
    k1=(1.0, 1.0, 2.0),
    k2=(2.0, 2.0, 3.0),
    thrust_limit_m_s2=20.18,
    g=9.81,
)


@pytest.fixture(scope="session")
def design() -> Design:
    return PAPER_DESIGN


@pytest.fixture(scope="session")
def tracker() -> Tracker:
    return Tracker(PAPER_DESIGN, ThrustCurve())
