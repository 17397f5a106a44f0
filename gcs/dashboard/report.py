"""`gcs report FLIGHT_DIR`: PNG figures as in the paper's figures 5-10 and an IAE table.

matplotlib is an optional extra (`pip install flat-gcs[report]`); the figures are drawn from the
same series as the dashboards (gcs.dashboard.series), in degrees for the angles as in the paper.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.dashboard.flight_dir import RecordedFlight
from gcs.dashboard.series import SERIES, RunningIAE, derive
from gcs.errors import GcsError
from gcs.mission.model import Mission

DEG_SERIES = ("reference_angles", "attitude")
FIGURES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("fig05_reference_angles.png", "Figure 5: reference angles, eps(t) and eps_d", ("reference_angles",)),
    ("fig06_path_3d.png", "Figure 6: flown path against the plan", ()),
    ("fig07_position.png", "Figure 7: position per axis against the reference", ("position/x", "position/y",
                                                                                   "position/z")),
    ("fig08_attitude.png", "Figures 8-9: roll, pitch, yaw against roll_r, pitch_r and +-eps_c", ("attitude",)),
    ("u_virtual_inputs.png", "u_q against +-U_q (eq. 39-40)", ("virtual_input/x", "virtual_input/y",
                                                                   "virtual_input/z")),
    ("fig10_thrust.png", "Figure 10: T_r against the reference thrust and its limits", ("thrust",)),
    ("error_iae_jitter.png", "Position error, running IAE and loop jitter", ("error", "iae", "timing")),
)


@dataclass(frozen=True)
class IaeRow:
    """One row of the IAE table."""

    window: str
    t_from_s: float
    t_to_s: float
    iae_m_s: float


def series_arrays(rec: RecordedFlight) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Flight time and, per series path, a (N, columns) array: the same numbers the dashboard logs."""
    f = rec.flight
    g = f.g if f is not None else 9.81
    iae = RunningIAE()
    derived = [derive(s, g, iae) for s in rec.ticks]
    t = np.array([s.t_s for s in rec.ticks], dtype=float)
    out = {s.path: np.array([[get(x, d, f) for _, get in s.columns] for x, d in zip(rec.ticks, derived, strict=True)],
                            dtype=float) for s in SERIES}
    return t, out


def iae_table(rec: RecordedFlight) -> list[IaeRow]:
    """IAE over the paper's window [0, 20] s, the whole flight from t = 0, and the summary's figure."""
    t = np.array([s.t_s for s in rec.ticks], dtype=float)
    err = np.array([math.dist(s.p_ref_W, s.p_W) for s in rec.ticks], dtype=float)

    def integral(a: float, b: float) -> float:
        m = (t >= a - 1e-9) & (t <= b + 1e-9) & np.isfinite(err)
        if m.sum() < 2:
            return 0.0
        tt, ee = t[m], err[m]
        return float(np.sum(0.5 * (ee[1:] + ee[:-1]) * np.diff(tt)))

    rows = [IaeRow("paper window (section 5.3)", 0.0, 20.0, integral(0.0, 20.0)),
            IaeRow("whole flight from t = 0", 0.0, float(t[-1]), integral(0.0, float(t[-1])))]
    if isinstance(rec.summary.get("iae"), (int, float)):
        w = rec.summary.get("iae_window_s") or [math.nan, math.nan]
        rows.append(IaeRow("summary.json (the loop's own figure)", float(w[0]), float(w[1]), float(rec.summary["iae"])))
    return rows


def write_report(rec: RecordedFlight, out_dir: Path) -> list[Path]:
    """Write the PNG figures, iae.csv and iae.md into out_dir; return the paths written."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise GcsError("gcs report needs matplotlib: pip install 'flat-gcs[report]'") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    t, arrays = series_arrays(rec)
    by_path = {s.path: s for s in SERIES}
    written = []
    for name, title, paths in FIGURES:
        if not paths:
            fig = plt.figure(figsize=(7, 6))
            ax = fig.add_subplot(projection="3d")
            p = np.array([s.p_W for s in rec.ticks])
            if rec.flight is not None:
                plan = np.asarray(rec.flight.plan_p_W)
                ax.plot(plan[:, 0], plan[:, 1], plan[:, 2], "r--", label="plan")
                wp = np.asarray(rec.flight.waypoints_W)
                ax.scatter(wp[:, 0], wp[:, 1], wp[:, 2], c="r", marker="o", label="waypoints")
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "b-", label="flown")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.set_zlabel("z [m]")
            ax.legend()
            ax.set_title(title)
        else:
            fig, axes = plt.subplots(len(paths), 1, figsize=(9, 2.6 * len(paths) + 0.6), sharex=True, squeeze=False)
            for ax, path in zip(axes[:, 0], paths, strict=True):
                s = by_path[path]
                data = arrays[path]
                scale, unit = (180.0 / math.pi, "deg") if path in DEG_SERIES else (1.0, s.unit)
                for j, (col, _) in enumerate(s.columns):
                    style = "--" if col.endswith("_ref") or col.startswith(("+", "-")) or col in (
                        "eps_d", "g-dg", "g+dg", "T_limit", "T_ref", "roll_r", "pitch_r") else "-"
                    ax.plot(t, data[:, j] * scale, style, color=np.array(s.colors[j]) / 255.0, label=col, lw=1.2)
                ax.set_ylabel(f"{path} [{unit}]")
                ax.grid(alpha=0.3)
                ax.legend(loc="upper right", fontsize=7, ncol=4)
            axes[-1, 0].set_xlabel("flight time [s]")
            fig.suptitle(title)
            fig.tight_layout()
        path_out = out_dir / name
        fig.savefig(path_out, dpi=110)
        plt.close(fig)
        written.append(path_out)
    rows = iae_table(rec)
    with (out_dir / "iae.csv").open("w", newline="") as fcsv:
        w = csv.writer(fcsv)
        w.writerow(["window", "t_from_s", "t_to_s", "iae_m_s"])
        for r in rows:
            w.writerow([r.window, f"{r.t_from_s:g}", f"{r.t_to_s:g}", f"{r.iae_m_s:.6f}"])
    md = ["| window | from [s] | to [s] | IAE [m s] |", "|---|---|---|---|"]
    md += [f"| {r.window} | {r.t_from_s:g} | {r.t_to_s:g} | {r.iae_m_s:.4f} |" for r in rows]
    (out_dir / "iae.md").write_text("\n".join(md) + "\n")
    written += [out_dir / "iae.csv", out_dir / "iae.md"]
    return written


def report(flight_dir: Path, out_dir: Path | None = None, mission: Mission | None = None) -> list[Path]:
    """Read a flight folder and write its report (default FLIGHT_DIR/report/)."""
    from gcs.dashboard.flight_dir import load_flight_dir

    rec = load_flight_dir(flight_dir, mission)
    return write_report(rec, out_dir or Path(flight_dir) / "report")
