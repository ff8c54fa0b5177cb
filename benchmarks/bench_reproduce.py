"""Wall time of ``reproduce all`` (quick and full settings) with 1 and 2 local jobs, cold and warm cache.

Usage::

    python benchmarks/bench_reproduce.py [--variants quick-1,quick-2,full-1,full-2] [--warm]

Each variant runs ``python -m aisac_teach reproduce all [--quick] --jobs J`` in
a subprocess with a fresh cache folder (cold), then, with ``--warm``, once more
on the same cache (warm: nothing is recomputed).  Results are printed as a
Markdown table and written to ``benchmarks/results/bench_reproduce.json``.
The full variants take tens of minutes each on two cores: run them one at a
time on an otherwise idle machine.  Timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(preset: str, jobs: int, cache: Path, out: Path) -> float:
    cmd = [sys.executable, "-m", "aisac_teach", "reproduce", "all", "--jobs", str(jobs), "--cache", str(cache),
           "--out", str(out), "--no-progress"]
    if preset == "quick":
        cmd.append("--quick")
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
                   env={**os.environ, "MPLBACKEND": "Agg"})
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default="quick-1,quick-2", help="comma list of <quick|full>-<jobs>")
    ap.add_argument("--warm", action="store_true", help="also time a second run on the warm cache")
    args = ap.parse_args(argv)
    rows = []
    for v in args.variants.split(","):
        preset, jobs = v.split("-")
        with tempfile.TemporaryDirectory(prefix="bench_reproduce_") as tmp:
            cache, out = Path(tmp) / "cache", Path(tmp) / "out"
            cold = run(preset, int(jobs), cache, out)
            warm = run(preset, int(jobs), cache, out) if args.warm else None
        rows.append({"preset": preset, "jobs": int(jobs), "cold_s": round(cold, 1),
                     "warm_s": None if warm is None else round(warm, 1)})
        print(f"| {preset} | {jobs} | {cold:.1f} | {'' if warm is None else f'{warm:.1f}'} |", flush=True)
    res = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                       "load_avg_1min": os.getloadavg()[0]}, "rows": rows}
    path = ROOT / "benchmarks" / "results" / "bench_reproduce.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(res, indent=2))
    print("| preset | jobs | cold (s) | warm (s) |\n| --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['preset']} | {r['jobs']} | {r['cold_s']} | {r['warm_s'] if r['warm_s'] is not None else ''} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
