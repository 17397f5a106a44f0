"""The paper's Table 2 design (section 5.2), built directly for the unit tests."""

from __future__ import annotations

import math

from gcs.control.design import Design

PAPER_DESIGN = Design(
    eps_c=math.radians(8.0),
    U=(0.7168, 0.7168, 2.597),
    k1=(1.0, 1.0, 2.0),
    k2=(2.0, 2.0, 3.0),
    thrust_limit_m_s2=20.18,
    g=9.81,
)
