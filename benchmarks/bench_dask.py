"""How ``reproduce --scheduler`` scales with dask workers, beside local ``--jobs``, cold caches.

Usage::

    python benchmarks/bench_dask.py [--figures fig6a] [--preset quick] [--workers 1,2] [--drops 1]
        [--modes local,dask] [--out benchmarks/results/dask.md]

    # the full preset over 20 drops, both ways, two workers (53 min local, 88 min with dask on 2 cores):
    python benchmarks/bench_dask.py --figures all --preset full --drops 20 --workers 2 --out benchmarks/results/dask_full20.md --keep reproduce-results/full20

For each worker count W a ``distributed.LocalCluster(n_workers=W, threads_per_worker=1)``
is started here and ``python -m aisac_teach reproduce <figures> --<preset> --scheduler
tcp://...`` runs against it in a subprocess with a fresh cache; the same figures also run
with ``--jobs W`` (local processes).  The cluster's start-up is not timed (a real cluster
runs already).  On this 2-core machine more than 2 workers cannot help; on a cluster the
time of the rate-map cells divides by the workers until the per-figure serial parts (the
trajectory searches, drawing, the start-up of the command) dominate.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(args: list[str], keep: str | None = None) -> float:
    """Seconds of one cold ``reproduce`` run; ``keep``: a folder for its figures and claims (else discarded)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "aisac_teach", "reproduce", *args, "--cache", f"{tmp}/cache",
               "--out", keep or f"{tmp}/out", "--no-progress"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=ROOT, capture_output=True, text=True)
        return time.perf_counter() - t0


def kept_dir(keep: str | None, mode: str, workers: int) -> str | None:
    """The folder that keeps one run's outputs (``<keep>/<mode>-<workers>``), or None to discard them."""
    return None if keep is None else str(Path(keep) / f"{mode}-{workers}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", default="fig6a")
    ap.add_argument("--preset", default="quick", choices=("quick", "full"))
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--drops", type=int, default=1, help="UE drops of each run (reproduce --drops)")
    ap.add_argument("--modes", default="local,dask", help="local (--jobs W), dask (--scheduler), or both")
    ap.add_argument("--keep", default=None, help="folder for the runs' outputs (<mode>-<workers>/), else discarded")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "dask.md"))
    a = ap.parse_args()
    from distributed import LocalCluster

    figs = a.figures.split(",")
    preset = (["--quick"] if a.preset == "quick" else []) + ["--drops", str(a.drops)]
    modes = set(a.modes.split(","))
    if modes - {"local", "dask"}:  # "".split(",") is [""], so an empty --modes lands here too
        ap.error(f"--modes: local, dask or both, got {a.modes!r}")
    nan = float("nan")
    rows = []
    for w in [int(x) for x in a.workers.split(",")]:
        local = run([*figs, *preset, "--jobs", str(w)], kept_dir(a.keep, "local", w)) if "local" in modes else nan
        dask = nan
        if "dask" in modes:
            with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
                dask = run([*figs, *preset, "--scheduler", cluster.scheduler_address], kept_dir(a.keep, "dask", w))
        rows.append((w, local, dask))
        print(f"workers {w}: local --jobs {w} {local:.1f} s, dask {dask:.1f} s", flush=True)
    base_local, base_dask = rows[0][1], rows[0][2]
    lines = ["# `reproduce --scheduler` on a dask LocalCluster vs local `--jobs`", "",
             f"`python benchmarks/bench_dask.py --figures {a.figures} --preset {a.preset} --workers {a.workers} "
             f"--drops {a.drops} --modes {a.modes}` on "
             f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; cold caches, "
             f"load average at the end {os.getloadavg()[0]:.1f}.", "",
             "| workers | local `--jobs` s | speed-up | dask `--scheduler` s | speed-up |", "| --- | --- | --- | --- | --- |"]
    for w, local, dask in rows:
        lines.append(f"| {w} | {local:.1f} | {base_local / local:.2f}x | {dask:.1f} | {base_dask / dask:.2f}x |")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
