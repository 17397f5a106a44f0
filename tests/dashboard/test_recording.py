"""The live RerunDashboard's .rrd read back with RrdReader: every entity, the expected rows, the values."""

from __future__ import annotations

import math

import numpy as np
from rrd_read import rrd_rows

from gcs.dashboard.series import SERIES, entity_rows, series_entities


def test_every_entity_has_the_expected_rows(live_rrd, flight):
    rows = rrd_rows(live_rrd)
    n = len(flight.ticks)
    assert n == 2000
    expected = entity_rows("cf1", n, len(flight.events), len(flight.links))
    assert dict(rows) == expected
    assert rows["/world/cf1/vehicle"] == rows["/world/cf1/flown"] == 2000
    assert rows["/plots/cf1/attitude"] == 2001  # 2000 ticks + the static series names
    assert rows["/events/cf1"] == 4
    assert rows["/plots/cf1/link/frames"] == rows["/plots/cf1/link/clock_offset"] == 21
    assert len(series_entities("cf1")) == len(SERIES) == 14  # thrust_scale: docs/dashboards.md


def test_values_and_timelines_read_back(live_rrd, flight):
    from rerun.chunk import RrdReader

    chunks = [c for c in RrdReader(str(live_rrd)).stream().collect().stream()
              if str(c.entity_path) == "/plots/cf1/error" and not c.is_static]
    assert chunks
    assert sum(c.num_rows for c in chunks) == 2000
    # batched: a handful of chunks, not one per tick
    assert len(chunks) < 100
    table = [c.to_record_batch() for c in chunks]
    names = table[0].schema.names
    tcol = next(n for n in names if "flight_time" in n)
    scol = next(n for n in names if "Scalars:scalars" in n)
    t = np.concatenate([b.column(tcol).to_numpy().astype("int64") for b in table]) / 1e9
    err = np.concatenate([np.asarray(b.column(scol).to_pylist(), dtype=float)[:, 0] for b in table])
    order = np.argsort(t)
    t, err = t[order], err[order]
    want = np.array([math.dist(s.p_ref_W, s.p_W) for s in flight.ticks])
    assert np.allclose(t, [s.t_s for s in flight.ticks], atol=1e-9)
    assert np.allclose(err, want, rtol=1e-6)
