"""Which stored results are stale for today's code, and one command that recomputes them.

Usage::

    python scripts/regenerate.py --check          # list every stored file and whether it is stale (seconds)
    python scripts/regenerate.py --estimate       # the same, and how long recomputing would take on this machine
    python scripts/regenerate.py [--jobs 2]       # recompute the stale ones, then re-execute every chapter
    python scripts/regenerate.py --all [--jobs 2] # recompute all of them, stale or not

The stored files are those the chapters refuse when their keys differ from today's code
(CONTRIBUTING, "Refreshing stored outputs"): ``book/data/rate_maps_default.npz``
(``scripts/make_book_data.py``) and every ``book/data/claims_<preset>_<name>.json``
(``scripts/make_claims_data.py``), each recomputed with the preset, drops, method and model
changes it was stored with, so a new stored file needs no change here.  Staleness is the
chapters' own test: :func:`aisac_teach.rate_map_key` of the default maps, and
``make_claims_data.stale_keys`` of each claims file's settings.  Any change to the model,
``beamforming/``, ``trajectory/`` or the figure code of ``reproduce/`` makes them all stale
(docstrings and comments do not: the keys hash the syntax tree), except that a module only one
beamforming method runs (``fast.py``, ``dark.py``, ``polish.py``, ``powers.py``, ``rounds.py`` for ``"fast"``;
``paper.py`` for Alg. 4) keys only the files computed with that method
(:mod:`aisac_teach.reproduce.cachekey`), and ``--estimate`` prints that case too.  After a recomputation every
chapter is re-executed (``scripts/run_notebooks.py --jobs N``), since its printed outputs may
move; the time of each step is printed, and a claims table that changed is shown old beside new.

How long it takes: on the 2-core machine of the ninth session, with ``--jobs 2``, the default
rate maps 20 s, printed (20 drops) 489 s, echo01 (5) 117 s, radar (20) 2652 s, alg4 (1 drop,
``method="paper"``) 1982 s, the chapters 77 s: about 90 minutes, so start it early (66 minutes in
the eighteenth session, with the compiled dual search: CONTRIBUTING).  Machines
differ by 4x and more (the tenth session's took 81 ms for a slot the ninth's did in 22.5 ms),
so ``--estimate`` says what it would take *here*: it times a calibration (the median time of
``method="fast"`` on the 50 psi = 0 slots of ``benchmarks/bench_beamforming.py --seed 1``,
about 5 s) and scales each step's recorded time by the ratio to the calibration measured
where that step ran, for the stale steps and for a change to keyed code (every step).  The
record is ``benchmarks/results/regenerate_times.json``; each step that ends well is stored there
as it ends, with the calibration measured at the run's start (``--no-record``: not stored).

A regeneration longer than a session: every step goes through the rate-map and figure cache
(``$AISAC_TEACH_CACHE``, default ``~/.cache/aisac_teach``), which keeps every finished cell, so a
run that is stopped resumes where it was when the same command runs again on the same code (the
steps already written are fresh and skipped).  Give the resumed run ``--no-record``: its times
are only the remainder.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "book" / "data"
BOOK_MAPS = DATA / "rate_maps_default.npz"
CHAPTERS = "every chapter"
RECORD = ROOT / "benchmarks" / "results" / "regenerate_times.json"
CALIBRATION = ("median wall ms per slot of method='fast', psi = 0, over the 50 slots of "
               "benchmarks/bench_beamforming.py --seed 1 (the first call untimed)")
SCRIPTS = Path(__file__).resolve().parent
if str(SCRIPTS) not in sys.path:  # imported (tests), not run: make_claims_data is a sibling
    sys.path.insert(0, str(SCRIPTS))


def claims_files() -> list[Path]:
    """Every stored claims file, the default model first (its maps are the chapter's reference)."""
    return sorted(DATA.glob("claims_*_*.json"), key=lambda p: (not p.stem.endswith("_printed"), p.name))


def claims_command(path: Path, jobs: int) -> list[str]:
    """The ``make_claims_data.py`` command that recomputes ``path`` with the settings it was stored with."""
    doc = json.loads(path.read_text())
    cmd = [sys.executable, str(SCRIPTS / "make_claims_data.py"), "--name", doc["name"], "--preset", doc["preset"],
           "--drops", str(doc["drops"]), "--method", doc["method"], "--jobs", str(jobs)]
    for field, value in sorted(doc["model"].items()):
        cmd += ["--set", f"{field}={value}"]
    return cmd


def book_maps_stale() -> bool:
    """The trajectories chapter's test: the stored keys of the default maps against today's."""
    import numpy as np

    import aisac_teach as at

    if not BOOK_MAPS.exists():
        return True
    sc = at.Scenario.paper()
    with np.load(BOOK_MAPS) as stored:
        return any(str(stored[f"key_psi{psi}"]) != at.rate_map_key(sc, psi, str(stored["method"])) for psi in (0, 1))


def claims_stale(path: Path) -> bool:
    """The claims chapter's test, and the figures' code key: the stored keys of ``path`` against today's."""
    from make_claims_data import settings_for, stale_keys

    doc = json.loads(path.read_text())
    return doc["keys"] != stale_keys(settings_for(doc["preset"], doc["drops"], doc["method"], doc["model"]))


def plan(everything: bool, jobs: int) -> list[tuple[str, list[str]]]:
    """``(label, command)`` of every stored file to recompute (stale ones only unless ``everything``)."""
    steps = []
    if everything or book_maps_stale():
        steps.append((BOOK_MAPS.name, [sys.executable, str(SCRIPTS / "make_book_data.py"), "--jobs", str(jobs)]))
    for path in claims_files():
        if everything or claims_stale(path):
            steps.append((path.name, claims_command(path, jobs)))
    return steps


def claims_table(path: Path) -> dict:
    """``{claim id: (held, drops)}`` of a stored claims file (empty if missing)."""
    if not path.exists():
        return {}
    return {c["id"]: (c["held"], c["drops"]) for c in json.loads(path.read_text())["claims"]}


def shown(cmd: list[str]) -> str:
    """A command as one would type it from the project root."""
    script = Path(cmd[1])
    return " ".join(["python", str(script.relative_to(ROOT)) if script.is_relative_to(ROOT) else cmd[1]] + cmd[2:])


@functools.lru_cache(maxsize=1)
def _bench():
    """``benchmarks/bench_beamforming.py`` as a module (loaded once): its slots and worker are the calibration's."""
    spec = importlib.util.spec_from_file_location("bench_beamforming_calibration",
                                                  ROOT / "benchmarks" / "bench_beamforming.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


def calibrate_ms(slots: int = 50) -> float:
    """This machine's speed now: :data:`CALIBRATION` (``slots`` of them; the record's numbers use 50)."""
    bench = _bench()
    rows = bench.run_here(bench.make_slots(slots, 1), 0, "fast")
    return 1e3 * statistics.median(r["wall_s"] for r in rows)


def read_record(path: Path | None = None) -> dict:
    """The recorded step times (``{"steps": {label: {"seconds", "calibration_ms", "jobs", ...}}}``)."""
    path = RECORD if path is None else path
    return json.loads(path.read_text()) if path.exists() else {"calibration": CALIBRATION, "steps": {}}


def estimate(labels: list[str], record: dict, calibration_ms: float) -> list[tuple[str, float | None, dict | None]]:
    """``(label, estimated seconds here or None if never recorded, the record's entry)`` of each step.

    A step's recorded seconds scale by ``calibration_ms`` over the calibration measured where it ran:
    a rough rule (the steps are the same numpy, SciPy and Clarabel code as the calibration), good to
    decide whether a regeneration fits in the time left, not a benchmark.
    """
    out = []
    for label in labels:
        entry = record.get("steps", {}).get(label)
        out.append((label, None if entry is None else entry["seconds"] * calibration_ms / entry["calibration_ms"],
                    entry))
    return out


def _hours(seconds: float) -> str:
    return f"{seconds / 60:.0f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


def stored_methods() -> dict:
    """``{stored file: the beamforming method its maps were computed with}`` (a key covers that method's modules)."""
    import numpy as np

    out = {}
    if BOOK_MAPS.exists():
        with np.load(BOOK_MAPS) as stored:
            out[BOOK_MAPS.name] = str(stored["method"])
    for path in claims_files():
        out[path.name] = json.loads(path.read_text())["method"]
    return out


def print_estimate(stale_labels: list[str], jobs: int, calibration_ms: float, record: dict) -> None:
    """What :func:`estimate` gives for the stale steps and for every step, as ``--estimate`` prints it."""
    every = [BOOK_MAPS.name] + [p.name for p in claims_files()] + [CHAPTERS]
    by_method = {}
    for label, method in stored_methods().items():
        by_method.setdefault(method, []).append(label)
    print(f"\nthis machine: {calibration_ms:.1f} ms by the calibration ({CALIBRATION})")
    cases = [("the stale files now, then the chapters", stale_labels + [CHAPTERS] if stale_labels else []),
             ("a change to keyed code that every method runs (every file, then the chapters)", every)]
    cases += [(f"a change to a module only method {m!r} runs (its files, then the chapters)", labels + [CHAPTERS])
              for m, labels in sorted(by_method.items()) if len(by_method) > 1]
    for title, labels in cases:
        if not labels:
            print(f"{title}: nothing to recompute")
            continue
        rows = estimate(labels, record, calibration_ms)
        known = [sec for _, sec, _ in rows if sec is not None]
        print(f"{title}: about {_hours(sum(known))} here with --jobs {jobs}"
              + ("" if len(known) == len(rows) else " and the steps never recorded"))
        for label, sec, entry in rows:
            if entry is None:
                print(f"  {label}: never recorded")
                continue
            note = "" if entry.get("jobs") == jobs else f", recorded with --jobs {entry.get('jobs')}"
            print(f"  {label}: {sec:.0f} s ({entry['seconds']:.0f} s where the calibration took "
                  f"{entry['calibration_ms']:.1f} ms{note})")


def update_record(times: list[tuple[str, float]], calibration_ms: float, jobs: int, path: Path | None = None) -> None:
    """Store the seconds of the steps a run did, each with the run's calibration, in the record."""
    path = RECORD if path is None else path
    record = read_record(path)
    record["calibration"] = CALIBRATION
    stamp = {"calibration_ms": round(calibration_ms, 2), "jobs": jobs, "date": time.strftime("%Y-%m-%d"),
             "machine": f"{platform.machine()}, {_bench().cpu_model()}, {os.cpu_count()} CPUs"}
    for label, seconds in times:
        record.setdefault("steps", {})[label] = {"seconds": round(seconds, 3), **stamp}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")


def run(label: str, cmd: list[str]) -> float:
    """Run one step (its output streams through); returns its seconds; raises if it fails.

    The chapters run without ``AISAC_TEACH_CACHE``: their stored outputs must be what a run with
    the default cache prints (the reproduce chapter names the cache it looked in), while the data
    steps keep a cache set for a long regeneration (CONTRIBUTING: resuming one).
    """
    print(f"== {label}: {shown(cmd)}", flush=True)
    env = {k: v for k, v in os.environ.items() if not (label == CHAPTERS and k == "AISAC_TEACH_CACHE")}
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, env=env)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only list the stored files and whether they are stale")
    ap.add_argument("--estimate", action="store_true",
                    help="as --check, and estimate how long recomputing would take on this machine (about 5 s more)")
    ap.add_argument("--all", action="store_true", help="recompute every stored file, stale or not")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes for every step (default 2)")
    ap.add_argument("--no-record", action="store_true",
                    help="do not store the step times: for a run that resumes from a rate-map cache an earlier, "
                         "stopped run filled (its times are not what a step costs)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be a positive integer, got {args.jobs}")
    if args.check or args.estimate:
        stale = dict(plan(False, args.jobs))
        for name in [BOOK_MAPS.name] + [p.name for p in claims_files()]:
            print(f"{name}: " + (f"STALE (recompute: {shown(stale[name])})" if name in stale else "fresh"))
        if args.estimate:
            print_estimate(list(stale), args.jobs, calibrate_ms(), read_record())
        return 1 if stale else 0
    steps = plan(args.all, args.jobs)
    if not steps:
        print("every stored file is fresh for today's code; nothing to recompute")
        return 0
    before = {p.name: claims_table(p) for p in claims_files()}
    calibration_ms = calibrate_ms()  # this run's speed, stored with its step times for later estimates
    times = []
    steps.append((CHAPTERS, [sys.executable, str(SCRIPTS / "run_notebooks.py"), "--jobs", str(args.jobs)]))
    where = RECORD.relative_to(ROOT) if RECORD.is_relative_to(ROOT) else RECORD
    for label, cmd in steps:
        try:
            times.append((label, run(label, cmd)))
        except subprocess.CalledProcessError as err:
            print(f"regenerate.py: {label} failed (exit code {err.returncode}); the steps before it are done: "
                  f"{', '.join(done for done, _ in times) or 'none'}", file=sys.stderr)
            return 1
        if not args.no_record:  # each step as it ends: a run stopped later (a session's end) keeps what it measured
            update_record(times[-1:], calibration_ms, args.jobs)
    print(f"\n== seconds per step (calibration {calibration_ms:.1f} ms; "
          + ("not recorded: --no-record)" if args.no_record else f"recorded in {where})"))
    for label, seconds in times:
        print(f"{label}: {seconds:.0f} s")
    for path in claims_files():
        old, new = before.get(path.name, {}), claims_table(path)
        moved = {k: (old.get(k), v) for k, v in new.items() if old.get(k) != v}
        print(f"{path.name}: " + ("the same held / judged drops for every claim" if not moved else
                                  "; ".join(f"{k} {o[0] if o else '-'}/{o[1] if o else '-'} -> {n[0]}/{n[1]}"
                                            for k, (o, n) in moved.items())))
    print("then: git diff --stat; compare the chapters' printed numbers with the README and the book's prose")
    return 0


if __name__ == "__main__":
    sys.exit(main())
