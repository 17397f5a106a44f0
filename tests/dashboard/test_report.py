"""`gcs report`: the PNG figures and the IAE table of a flight folder."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from gcs.cli import main
from gcs.dashboard.flight_dir import load_flight_dir
from gcs.dashboard.report import FIGURES, iae_table, series_arrays

pytest.importorskip("matplotlib")


def test_report_writes_every_figure_and_the_iae_table(flight_folder, flight, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", str(flight_folder), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name, _, _ in FIGURES:
        png = out / name
        assert f"wrote {png}" in printed
        data = png.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 20_000
    rows = list(csv.DictReader((out / "iae.csv").open()))
    assert [r["window"] for r in rows] == ["paper window (section 5.3)", "whole flight from t = 0",
                                           "summary.json (the loop's own figure)"]
    # independent trapezoid over the flown ticks (100 Hz) against the table
    t = np.array([s.t_s for s in flight.ticks])
    e = np.array([math.dist(s.p_ref_W, s.p_W) for s in flight.ticks])
    assert float(rows[0]["iae_m_s"]) == pytest.approx(float(np.trapezoid(e, t)), abs=2e-6)
    # the summary's figure (1 kHz simulator samples) and the 100 Hz ticks agree to the sampling error
    assert float(rows[2]["iae_m_s"]) == pytest.approx(flight.iae, abs=1e-6)  # 6 decimals in the CSV
    assert float(rows[0]["iae_m_s"]) == pytest.approx(flight.iae, rel=0.02)
    md = (out / "iae.md").read_text().splitlines()
    assert md[0] == "| window | from [s] | to [s] | IAE [m s] |"
    assert len(md) == 5


def test_report_series_are_the_dashboard_series(flight_folder):
    rec = load_flight_dir(flight_folder)
    t, arrays = series_arrays(rec)
    assert len(t) == 2000
    assert arrays["attitude"].shape == (2000, 7)
    # angles in degrees (as the paper plots them): +-eps_c columns are the design's 8 degrees; the thrust
    # limit 20.18 m/s^2
    assert np.allclose(arrays["attitude"][:, 5], 8.0)
    assert np.allclose(arrays["attitude"][:, 0], [math.degrees(s.roll) for s in rec.ticks])
    assert np.allclose(arrays["thrust"][:, 4], 20.18)
    assert np.all(np.abs(arrays["attitude"][:, 3]) <= 8.0)
    assert np.all(np.abs(arrays["virtual_input/y"][:, 0]) <= arrays["virtual_input/y"][:, 2] + 1e-12)
    iae = arrays["iae"][:, 0]
    assert np.all(np.diff(iae) >= 0)
    assert iae[-1] == pytest.approx(iae_table(rec)[1].iae_m_s, rel=1e-9)
