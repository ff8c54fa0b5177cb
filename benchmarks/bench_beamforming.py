"""Time per slot and throughput of ``method="fast"`` against main's fast and the paper method, same slots, same run.

Usage::

    python benchmarks/bench_beamforming.py [--slots 60] [--seed 0] [--psi 0,1] [--paper-slots 6]
        [--baseline-rev 82cff4f | --main DIR] [--ul-qos both|clean|echo] [--sensing-model paper|radar]
        [--repeats 1] [--out benchmarks/results/beamforming.md]

The slots are random but fixed by ``--seed``: altitudes 60-350 m, UE drops
(``Scenario.paper(seed=...)``), cells, both ``ul_qos`` readings (``--ul-qos`` keeps one) and both
readings of the communication thresholds (calibrated, and 0.3 dB as printed), under the printed
sensing channel (``--sensing-model radar``: the radar model of the sensing issue instead, whose
slots cost far more; a baseline older than that model refuses it).
This checkout's ``optimize_beamforming(..., "fast")`` and the baseline's (``--main DIR``,
another checkout of the package, or by default the commit ``--baseline-rev``, checked out by
``git worktree`` into a temporary folder: 82cff4f is the fast method before the batched
search) each run in a process of their own (``PYTHONPATH=<checkout>``), and every slot runs on
one and then on the other, ``--repeats`` times with the order reversed each time, a slot's time
being the least of its repeats: the two times of a slot are taken seconds apart, so a drift of
this shared machine's speed (2x within one run, seen here) moves both.  ``"paper"`` runs on the
first ``--paper-slots`` slots, in this process.  Reported: median wall and CPU (process) time per
slot, the ratios of median wall times, median throughput and feasible share, and slot by slot
the throughput of this fast against main's (how many lower than main's by more than 1e-6
relative, the worst ratio).  The first call of each method in each process is not timed
(imports, cvxpy compilation).  Speed is measured here, never asserted in tests; on a loaded
machine wall time exceeds CPU time.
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
    if "sensing_model" in s:  # absent: the printed channel, as before the option (older baselines lack the field)
        kw["sensing_model"] = s["sensing_model"]
    if s["literal_thresholds"]:
        kw.update(sinr_dl_min_db=0.3, sinr_ul_min_db=0.3)
    sc = at.Scenario.paper(seed=s["ue_seed"], params=at.SystemParams.paper(**kw))
    q = sc.position_of(*s["cell"])
    if "shift_m" in s:  # benchmarks/stability.py: the cell centre moved along x by that many metres
        q = q + np.array([s["shift_m"], 0.0])
    return sc, q

def run(slots, psi, method, options=None):
    run_one(slots[0], psi, method, options)  # warm-up, untimed
    return [run_one(s, psi, method, options) for s in slots]

def serve():
    """One JSON job per line on stdin ({"slot", "psi", "method"}), one JSON result line back."""
    for line in sys.stdin:
        job = json.loads(line)
        print(json.dumps(run_one(job["slot"], job["psi"], job["method"])), flush=True)

def run_one(s, psi, method, options=None):
    sc, q = make(s)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = at.optimize_beamforming(sc, q, psi, method, allow_infeasible=True, **(options or {}))
        thr, feas = float(res.throughput), bool(res.feasible)
    except at.InfeasibleError:
        thr, feas = float("nan"), False
    return {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0, "throughput": thr, "feasible": feas}

if __name__ == "__main__":
    if "--serve" in sys.argv:
        serve()
    else:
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


#: How a report names each sensing model of ``--sensing-model`` (this benchmark, profile_fast.py, stability.py).
MODEL_TEXT = {"paper": "the printed sensing channel", "radar": "the radar sensing model"}


def select_slots(n: int, seed: int, ul_qos: str = "both", sensing_model: str = "paper") -> list[dict]:
    """:func:`make_slots`, keeping one ``ul_qos`` reading (unless ``"both"``) and tagged with a sensing model.

    The printed model leaves the slots untagged, so a baseline older than the ``sensing_model``
    field runs them as before.
    """
    slots = make_slots(n, seed)
    if ul_qos != "both":
        slots = [s for s in slots if s["ul_qos"] == ul_qos]
    if sensing_model != "paper":
        slots = [{**s, "sensing_model": sensing_model} for s in slots]
    return slots


def run_here(slots, psi, method, options=None):
    ns: dict = {"__name__": "bench_worker"}
    exec(WORKER, ns)
    return ns["run"](slots, psi, method, options)


class Worker:
    """A process of ``WORKER --serve`` on the package at ``root``: ``run(slot, psi, method)`` times one slot there."""

    def __init__(self, root: str):
        env = {**os.environ, "PYTHONPATH": str(root), "MPLBACKEND": "Agg"}
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER, "--serve"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env, cwd=str(root))
        self.warm = set()

    def run(self, slot, psi, method="fast"):
        job = {"slot": slot, "psi": psi, "method": method}
        if (psi, method) not in self.warm:  # the first call of each method is untimed (imports, compilation)
            self._ask(job)
            self.warm.add((psi, method))
        return self._ask(job)

    def _ask(self, job):
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"benchmark worker exited with {self.proc.wait()}")
        return json.loads(line)

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def run_paired(workers: dict, slots, psi, repeats: int = 1) -> dict:
    """Every slot on every worker in turn, ``repeats`` times (the order reversed each time): rows per worker.

    A slot's timings on the two checkouts are taken seconds apart, so a drift of the machine's
    speed (seen here: 2x within one run) moves both; a row keeps the least wall and CPU time of
    its repeats and the throughput of the first (the method is deterministic).
    """
    names = list(workers)
    rows = {n: [] for n in names}
    for s in slots:
        got = {n: [] for n in names}
        for r in range(repeats):
            for n in (names if r % 2 == 0 else names[::-1]):
                got[n].append(workers[n].run(s, psi))
        for n in names:
            first = got[n][0]
            rows[n].append({**first, "wall_s": min(g["wall_s"] for g in got[n]),
                            "cpu_s": min(g["cpu_s"] for g in got[n])})
    return rows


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
    ap.add_argument("--ul-qos", default="both", choices=("both", "clean", "echo"),
                    help="keep only the slots with this reading of (P1c) (default both)")
    ap.add_argument("--sensing-model", default="paper", choices=("paper", "radar"),
                    help="the sensing channel of every slot (default paper, the printed one)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs of each slot on each checkout, in turn; a slot's time is the least (default 1)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "beamforming.md"))
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be a positive integer, got {args.repeats}")
    args.main, baseline, flag = baseline_of(args.main, args.baseline_rev)
    sys.path.insert(0, str(ROOT))
    import aisac_teach as at

    slots = select_slots(args.slots, args.seed, args.ul_qos, args.sensing_model)
    extra = (f" --ul-qos {args.ul_qos}" if args.ul_qos != "both" else "") + \
        (f" --sensing-model {args.sensing_model}" if args.sensing_model != "paper" else "") + \
        (f" --repeats {args.repeats}" if args.repeats > 1 else "")
    load0 = os.getloadavg()[0]
    lines = [
        "# Beamforming benchmark",
        "",
        f"`python benchmarks/bench_beamforming.py --slots {args.slots} --seed {args.seed} --psi {args.psi} "
        f"--paper-slots {args.paper_slots}{flag}{extra}` on {platform.machine()}, {cpu_model()}, {os.cpu_count()} "
        f"CPUs, Python {platform.python_version()}, aisac_teach {at.__version__}; this checkout and the baseline "
        f"{baseline} each in a process of its own, every slot on one and then the other (each of "
        f"{args.repeats} repeats in turn, the order reversed each time; a slot's time is the least). Slots: "
        f"altitudes {', '.join(f'{a:.0f}' for a in ALTITUDES_M)} m, random UE drops and cells, "
        f"{'both `ul_qos`' if args.ul_qos == 'both' else f'`ul_qos={args.ul_qos}` only'}, calibrated and printed "
        f"(0.3 dB) thresholds, {MODEL_TEXT[args.sensing_model]}.",
        "",
        "| psi | method | slots | median wall ms/slot | median CPU ms/slot | max wall s | median throughput | feasible |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    notes, record = [], {"slots": slots, "rows": {}}
    workers = {"fast": Worker(ROOT), "main fast": Worker(args.main)}
    for psi in [int(p) for p in args.psi.split(",")]:
        res = run_paired(workers, slots, psi, args.repeats)
        if args.paper_slots:
            res["paper"] = run_here(slots[: args.paper_slots], psi, "paper")
        for name, rows in res.items():
            groups = [("", rows)]
            if name != "paper" and psi and args.ul_qos == "both":  # the two readings of (P1c) cost very differently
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
        paired = statistics.median(b["cpu_s"] / a["cpu_s"] for a, b in zip(res["fast"], res["main fast"]))
        note = (f"psi = {psi}: main fast / fast median wall time = {sm['median_wall_s'] / sf['median_wall_s']:.2f}x "
                f"(CPU {sm['median_cpu_s'] / sf['median_cpu_s']:.2f}x; slot by slot, the median CPU ratio "
                f"{paired:.3f}); slot by slot vs main fast on "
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
    for w in workers.values():
        w.close()
    lines += ["", *[f"- {n}" for n in notes], "",
              f"Load average (1 min) at start / end: {load0:.1f} / {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; "
              "wall times above CPU times mean the machine was shared. The first call of each method is untimed.",
              f"Per-slot data: `{Path(args.out).with_suffix('.json').name}` next to this file."]
    write_report(args.out, lines, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
