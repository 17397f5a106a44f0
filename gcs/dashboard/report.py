"""`gcs report FLIGHT_DIR`: PNG figures as in the paper's figures 5-10 and an IAE table.

matplotlib is an optional extra (`pip install flat-gcs[report]`); the figures are drawn from the
same series as the dashboards (gcs.dashboard.series), in degrees for the angles as in the paper, from
the first tick flown on a valid state, with the emulator's ground truth beside the estimate when the
folder has truth.csv.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.dashboard.flight_dir import RecordedFlight
from gcs.dashboard.series import GREEN, SERIES, TRUTH_SERIES, RunningIAE, derive, truth_values
from gcs.errors import GcsError
from gcs.mission.model import Mission

FIGURES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("fig05_reference_angles.png", "Figure 5: reference angles, eps(t) and eps_d", ("reference_angles",)),
    ("fig06_path_3d.png", "Figure 6: flown path against the plan", ()),
    ("fig07_position.png", "Figure 7: position per axis against the reference", ("position/x", "position/y",
                                                                                   "position/z")),
    ("fig08_attitude.png", "Figures 8-9: roll, pitch, yaw against roll_r, pitch_r and +-eps_c", ("attitude",)),
    ("u_virtual_inputs.png", "u_q against +-U_q (eq. 39-40)", ("virtual_input/x", "virtual_input/y",
                                                                   "virtual_input/z")),
    ("fig10_thrust.png", "Figure 10: T_r against the reference thrust and its limits", ("thrust",)),
    ("error_iae_jitter.png", "Position error, running IAE and loop timing", ("error", "iae", "timing")),
)


def thrust_ylim(data: np.ndarray, columns: tuple[str, ...]) -> tuple[float, float] | None:
    """Figure 10's y range: T_r, T_ref and g +- dg with a margin, so the thrust is readable; T_limit
    (about twice hover) stays out of the range and is named on the figure instead."""
    cols = [j for j, c in enumerate(columns) if c != "T_limit"]
    vals = data[:, cols]
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return None
    lo, hi = float(vals.min()), float(vals.max())
    pad = max(0.1 * (hi - lo), 0.2)
    return lo - pad, hi + pad


def _thrust_range(ax: object, data: np.ndarray, s: object) -> None:
    names = tuple(c for c, _ in s.columns)
    lim = thrust_ylim(data, names)
    if lim is None:
        return
    ax.set_ylim(*lim)
    t_limit = data[:, names.index("T_limit")]
    if np.isfinite(t_limit).any() and np.nanmax(t_limit) > lim[1]:
        ax.text(0.01, 0.95, f"T_limit = {np.nanmax(t_limit):.2f} m/s^2 (above the plot)", transform=ax.transAxes,
                va="top", fontsize=7)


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


def figure_data(rec: RecordedFlight) -> tuple[np.ndarray, dict[str, np.ndarray], list[Any],
                                               dict[str, np.ndarray] | None]:
    """What the figures draw: flight time, the series, the ticks and the truth series (None without
    truth.csv), from the first tick flown on a valid state (rec.valid_from_s) on."""
    t_all, arrays_all = series_arrays(rec)
    keep = t_all >= rec.valid_from_s - 1e-9
    ticks = [s for s, k in zip(rec.ticks, keep, strict=True) if k]
    truth = None
    if rec.truth_p_W is not None:
        truth = {k: v[keep] for k, v in truth_values(rec.ticks, rec.truth_p_W).items()}
    return t_all[keep], {k: v[keep] for k, v in arrays_all.items()}, ticks, truth


def _timing_note(rec: RecordedFlight) -> str:
    """What the jitter/compute panel cannot show for this flight, said on the figure."""
    loop = rec.summary.get("loop") or {}
    comp = loop.get("compute_us") or {}
    live = (f"the loop's own compute time (summary.json): median {comp['median']:.0f} us, p99 {comp['p99']:.0f} us"
            if isinstance(comp.get("median"), (int, float)) and isinstance(comp.get("p99"), (int, float))
            else "compute time per tick is not in the flight record")
    if rec.summary.get("clock", rec.summary.get("mode")) == "lockstep":
        return ("lockstep: the loop waits for the vehicle's reply to each setpoint, so jitter is 0 by construction;\n"
                + live)
    return "compute time per tick is not in the tlog (NaN); " + live


def write_report(rec: RecordedFlight, out_dir: Path) -> list[Path]:
    """Write the PNG figures, iae.csv and iae.md into out_dir; return the paths written.

    The figures start at the first tick flown on a valid state (rec.valid_from_s: after the unlock, whose
    state is the estimate still settling on the ground); the emulator's ground truth (truth.csv) is drawn
    beside the estimate where the folder has it.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise GcsError("gcs report needs matplotlib: pip install 'flat-gcs[report]'") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    t, arrays, ticks, truth = figure_data(rec)
    by_path = {s.path: s for s in SERIES}
    written = []
    for name, title, paths in FIGURES:
        if not paths:
            fig = plt.figure(figsize=(7, 6))
            ax = fig.add_subplot(projection="3d")
            p = np.array([s.p_W for s in ticks])
            if rec.flight is not None:
                plan = np.asarray(rec.flight.plan_p_W)
                ax.plot(plan[:, 0], plan[:, 1], plan[:, 2], "r--", label="plan")
                wp = np.asarray(rec.flight.waypoints_W)
                ax.scatter(wp[:, 0], wp[:, 1], wp[:, 2], c="r", marker="o", label="waypoints")
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "b-", label="flown (estimate)")
            if truth is not None:
                tp = np.column_stack([truth[f"position/{q}/truth"][:, 0] for q in "xyz"])
                ax.plot(tp[:, 0], tp[:, 1], tp[:, 2], "-", color=np.array(GREEN) / 255.0, label="flown (truth)")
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
                if path == "timing":
                    ax.text(0.01, 0.95, _timing_note(rec), transform=ax.transAxes, va="top", fontsize=7,
                            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "grey"})
                for j, (col, _) in enumerate(s.columns):
                    style = "--" if col.endswith("_ref") or col.startswith(("+", "-")) or col in (
                        "eps_d", "g-dg", "g+dg", "T_limit", "T_ref", "roll_r", "pitch_r") else "-"
                    ax.plot(t, data[:, j], style, color=np.array(s.colors[j]) / 255.0, label=col, lw=1.2)
                for ts in TRUTH_SERIES if truth is not None else ():
                    if ts.path.rsplit("/", 1)[0] == path:
                        for j, col in enumerate(ts.columns):
                            ax.plot(t, truth[ts.path][:, j], "-", color=np.array(ts.colors[j]) / 255.0, label=col,
                                    lw=1.0)
                if path == "thrust":
                    _thrust_range(ax, data, s)
                ax.set_ylabel(f"{path} [{s.unit}]")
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
