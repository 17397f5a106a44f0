"""What a new user pays: a fresh venv's install time and size, then the first `gcs fly` against warm ones.

    python tests/benchmarks/bench_first_run.py [--venv /tmp/flat-gcs-fresh] [--warm 3]

Creates the venv (deleted first if it exists), `pip install -e .` into it (from pip's cache if warm:
the download on a fresh machine comes on top), prints the install's wall time and size with its five
largest packages, then flies missions/paper.yaml once (the first run) and --warm more times (median),
each in a new process, and prints the machine's load average. Not a test: no figure is asserted.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _du(path: Path) -> int:
    total = 0
    for dirpath, _dirs, files in os.walk(path):
        for f in files:
            p = Path(dirpath) / f
            if not p.is_symlink():
                total += p.stat().st_size
    return total


def _timed(argv: list[str], **kw: object) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)  # type: ignore[call-overload]
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", type=Path, default=Path(tempfile.gettempdir()) / "flat-gcs-fresh")
    ap.add_argument("--warm", type=int, default=3)
    args = ap.parse_args()
    venv = args.venv
    shutil.rmtree(venv, ignore_errors=True)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    t_install = _timed([sys.executable, "-m", "venv", str(venv)])
    t_install += _timed([str(venv / "bin" / "pip"), "install", "-q", "-e", str(ROOT)])
    site = next((venv / "lib").glob("python3*/site-packages"))
    sizes = sorted(((_du(p), p.name) for p in site.iterdir() if p.is_dir()), reverse=True)[:5]
    print(f"install: {t_install:.1f} s wall, {_du(venv) / 1e9:.2f} GB; largest: "
          + ", ".join(f"{name} {n / 1e6:.0f} MB" for n, name in sizes))
    gcs = str(venv / "bin" / "gcs")
    with tempfile.TemporaryDirectory() as tmp:
        def fly(i: int) -> float:
            return _timed([gcs, "fly", str(ROOT / "missions" / "paper.yaml"), "--out", f"{tmp}/f{i}",
                           "--telemetry", "off"], cwd=tmp)

        first = fly(0)
        warm = [fly(i + 1) for i in range(args.warm)]
    print(f"gcs fly missions/paper.yaml: first run {first:.2f} s, warm median {statistics.median(warm):.2f} s "
          f"({', '.join(f'{w:.2f}' for w in warm)}); load average {os.getloadavg()[0]:.1f} at the end")
    shutil.rmtree(venv, ignore_errors=True)


if __name__ == "__main__":
    main()
