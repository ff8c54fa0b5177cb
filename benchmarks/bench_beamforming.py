"""Time per slot and throughput of ``method="fast"`` against main's fast and the paper method, same slots, same run.

Usage::

    python benchmarks/bench_beamforming.py [--slots 60] [--seed 0] [--psi 0,1] [--paper-slots 6]
        [--baseline-rev 82cff4f | --main DIR] [--out benchmarks/results/beamforming.md]

The slots are random but fixed by ``--seed``: altitudes 60-350 m, UE drops
(``Scenario.paper(seed=...)``), cells, both ``ul_qos`` readings and both
readings of the communication thresholds (calibrated, and 0.3 dB as printed).
For every slot and psi this checkout's ``optimize_beamforming(..., "fast")``
runs in this process; the baseline (``--main DIR``, another checkout of the
package, or by default the commit ``--baseline-rev``, checked out by ``git worktree`` into a
temporary folder: 82cff4f is the fast method before the batched search) runs the same slots in a subprocess with ``PYTHONPATH=<main>`` during
the same run, so both see the same machine load; ``"paper"`` runs on the first
``--paper-slots`` slots.  Reported: median wall and CPU (process) time per slot,
the ratios of median wall times, median throughput and feasible share, and
slot by slot the throughput of this fast against main's (how many lower than
main's by more than 1e-6 relative, the worst ratio).  The first call of each
method is not timed (imports, cvxpy compilation).  Speed is measured here,
never asserted in tests; on a loaded machine wall time exceeds CPU time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ALTITUDES_M = (60.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0)

# Runs one method over a list of slots; shared by this process and the subprocess on main.
WORKER = r'''
import json, sys, time
import numpy as np
import aisac_teach as at

def make(s):
    kw = dict(altitude_m=s["altitude_m"], ul_qos=s["ul_qos"])
    if s["literal_thresholds"]:
        kw.update(sinr_dl_min_db=0.3, sinr_ul_min_db=0.3)
    sc = at.Scenario.paper(seed=s["ue_seed"], params=at.SystemParams.paper(**kw))
    return sc, sc.position_of(*s["cell"])

def run(slots, psi, method, options=None):
    sc, q = make(slots[0])
    at.optimize_beamforming(sc, q, psi, method, allow_infeasible=True, **(options or {}))  # warm-up, untimed
    out = []
    for s in slots:
        sc, q = make(s)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            res = at.optimize_beamforming(sc, q, psi, method, allow_infeasible=True, **(options or {}))
            thr, feas = float(res.throughput), bool(res.feasible)
        except at.InfeasibleError:
            thr, feas = float("nan"), False
        out.append({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                    "throughput": thr, "feasible": feas})
    return out

if __name__ == "__main__":
    job = json.load(sys.stdin)
    json.dump(run(job["slots"], job["psi"], job["method"]), sys.stdout)
'''


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), for the reports' headers."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "CPU unknown"


def make_slots(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    slots = []
    for _ in range(n):
        slots.append({
            "altitude_m": float(rng.choice(ALTITUDES_M)),
            "ue_seed": int(rng.integers(0, 10_000)),
            "cell": [int(c) for c in rng.integers(0, 20, 2)],
            "ul_qos": str(rng.choice(["echo", "clean"])),
            "literal_thresholds": bool(rng.random() < 0.3),
        })
    return slots


def run_here(slots, psi, method, options=None):
    ns: dict = {"__name__": "bench_worker"}
    exec(WORKER, ns)
    return ns["run"](slots, psi, method, options)


def run_main(main_root: str, slots, psi, method="fast"):
    env = {**os.environ, "PYTHONPATH": main_root, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", WORKER], input=json.dumps({"slots": slots, "psi": psi, "method": method}),
                          capture_output=True, text=True, env=env, cwd=main_root, check=True)
    return json.loads(proc.stdout)


def summary(rows):
    return {
        "median_wall_s": statistics.median(r["wall_s"] for r in rows),
        "median_cpu_s": statistics.median(r["cpu_s"] for r in rows),
        "max_wall_s": max(r["wall_s"] for r in rows),
        "median_throughput": float(np.nanmedian([r["throughput"] for r in rows])),
        "feasible": sum(r["feasible"] for r in rows) / len(rows),
    }


def compare(new, base):
    """Slot by slot: this fast vs the baseline, on slots where the baseline is feasible."""
    pairs = [(a["throughput"], b["throughput"], a["feasible"]) for a, b in zip(new, base) if b["feasible"]]
    lower = [(a, b) for a, b, fa in pairs if not fa or a < b - 1e-6 * abs(b)]
    higher = [(a, b) for a, b, fa in pairs if fa and a > b + 1e-6 * abs(b)]
    ratios = [a / b for a, b, fa in pairs if fa and b > 0]
    return {"slots": len(pairs), "lower": len(lower), "higher": len(higher),
            "min_ratio": min(ratios) if ratios else float("nan"), "max_ratio": max(ratios) if ratios else float("nan"),
            "lost_feasibility": sum(1 for a, b, fa in pairs if not fa)}


def write_report(out, lines, record) -> None:
    """The markdown report ``out`` and its per-slot data ``out`` with suffix ``.json`` (both benchmarks)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")


def _checkout(rev: str) -> str:
    """A detached ``git worktree`` of ``rev`` in a temporary folder (removed at exit)."""
    import atexit
    import tempfile

    path = Path(tempfile.mkdtemp(prefix="aisac-baseline-")) / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(path), rev], check=True)
    atexit.register(lambda: subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)],
                                           check=False))
    return str(path)


def baseline_of(main_dir, rev):
    """``(checkout, header label, command-line flag)`` of the baseline: ``main_dir``, or ``rev`` checked out.

    The header names the commit, not the temporary folder it was checked out in (this and
    ``bench_ratemap.py``).
    """
    if main_dir is None:
        return _checkout(rev), f"commit {rev} (a git worktree)", f" --baseline-rev {rev}"
    return main_dir, f"`{main_dir}`", f" --main {main_dir}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slots", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--psi", default="0,1")
    ap.add_argument("--paper-slots", type=int, default=6)
    ap.add_argument("--main", default=None, help="checkout whose aisac_teach is the baseline")
    ap.add_argument("--baseline-rev", default="82cff4f",
                    help="commit checked out as the baseline when --main is not given (default: before the batched search)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "beamforming.md"))
    args = ap.parse_args(argv)
    args.main, baseline, flag = baseline_of(args.main, args.baseline_rev)
    sys.path.insert(0, str(ROOT))
    import aisac_teach as at

    slots = make_slots(args.slots, args.seed)
    load0 = os.getloadavg()[0]
    lines = [
        "# Beamforming benchmark",
        "",
        f"`python benchmarks/bench_beamforming.py --slots {args.slots} --seed {args.seed} --psi {args.psi} "
        f"--paper-slots {args.paper_slots}{flag}` on {platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, aisac_teach {at.__version__}; baseline {baseline} in a subprocess "
        f"during the same run. Slots: altitudes {', '.join(f'{a:.0f}' for a in ALTITUDES_M)} m, random UE drops "
        "and cells, both `ul_qos`, calibrated and printed (0.3 dB) thresholds.",
        "",
        "| psi | method | slots | median wall ms/slot | median CPU ms/slot | max wall s | median throughput | feasible |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    notes, record = [], {"slots": slots, "rows": {}}
    for psi in [int(p) for p in args.psi.split(",")]:
        res = {
            "fast": run_here(slots, psi, "fast"),
            "main fast": run_main(args.main, slots, psi),
        }
        if args.paper_slots:
            res["paper"] = run_here(slots[: args.paper_slots], psi, "paper")
        for name, rows in res.items():
            groups = [("", rows)]
            if name != "paper" and psi:  # the two readings of (P1c) cost very differently with psi = 1
                groups += [(f", ul_qos={q}", [r for r, sl in zip(rows, slots) if sl["ul_qos"] == q])
                           for q in ("clean", "echo")]
            for tag, grp in groups:
                if not grp:
                    continue
                s = summary(grp)
                lines.append(f"| {psi} | {name}{tag} | {len(grp)} | {1e3 * s['median_wall_s']:.1f} | "
                             f"{1e3 * s['median_cpu_s']:.1f} | {s['max_wall_s']:.2f} | {s['median_throughput']:.3f} | "
                             f"{100 * s['feasible']:.0f} % |")
                print(lines[-1], flush=True)
        cmp_main = compare(res["fast"], res["main fast"])
        sf, sm = summary(res["fast"]), summary(res["main fast"])
        note = (f"psi = {psi}: main fast / fast median wall time = {sm['median_wall_s'] / sf['median_wall_s']:.1f}x "
                f"(CPU {sm['median_cpu_s'] / sf['median_cpu_s']:.1f}x); slot by slot vs main fast on "
                f"{cmp_main['slots']} slots: {cmp_main['lower']} lower, {cmp_main['higher']} higher, throughput "
                f"ratio {cmp_main['min_ratio']:.6f} to {cmp_main['max_ratio']:.6f}, "
                f"{cmp_main['lost_feasibility']} lost feasibility")
        if "paper" in res:
            sp = summary(res["paper"])
            k = len(res["paper"])
            fast_k = summary(res["fast"][:k])
            cmp_p = compare(res["fast"][:k], res["paper"])
            note += (f"; paper / fast median wall time on the first {k} slots = "
                     f"{sp['median_wall_s'] / fast_k['median_wall_s']:.0f}x, fast >= paper on "
                     f"{cmp_p['slots'] - cmp_p['lower']} of {cmp_p['slots']}")
        notes.append(note)
        print(note, flush=True)
        record["rows"][str(psi)] = res
    lines += ["", *[f"- {n}" for n in notes], "",
              f"Load average (1 min) at start / end: {load0:.1f} / {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; "
              "wall times above CPU times mean the machine was shared. The first call of each method is untimed.",
              f"Per-slot data: `{Path(args.out).with_suffix('.json').name}` next to this file."]
    write_report(args.out, lines, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
