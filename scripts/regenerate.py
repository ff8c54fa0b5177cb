"""Which stored results are stale for today's code, and one command that recomputes them.

Usage::

    python scripts/regenerate.py --check          # list every stored file and whether it is stale (seconds)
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
(docstrings and comments do not: the keys hash the syntax tree).  After a recomputation every
chapter is re-executed (``scripts/run_notebooks.py --jobs N``), since its printed outputs may
move; the time of each step is printed, and a claims table that changed is shown old beside new.

How long it takes: on the 2-core machine of the ninth session, with ``--jobs 2``, the default
rate maps 20 s, printed (20 drops) 489 s, echo01 (5) 117 s, radar (20) 2652 s, alg4 (1 drop,
``method="paper"``) 1982 s, the chapters 77 s: about 90 minutes, so start it early.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "book" / "data"
BOOK_MAPS = DATA / "rate_maps_default.npz"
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


def run(label: str, cmd: list[str]) -> float:
    """Run one step (its output streams through); returns its seconds; raises if it fails."""
    print(f"== {label}: {shown(cmd)}", flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only list the stored files and whether they are stale")
    ap.add_argument("--all", action="store_true", help="recompute every stored file, stale or not")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes for every step (default 2)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be a positive integer, got {args.jobs}")
    if args.check:
        stale = dict(plan(False, args.jobs))
        for name in [BOOK_MAPS.name] + [p.name for p in claims_files()]:
            print(f"{name}: " + (f"STALE (recompute: {shown(stale[name])})" if name in stale else "fresh"))
        return 1 if stale else 0
    steps = plan(args.all, args.jobs)
    if not steps:
        print("every stored file is fresh for today's code; nothing to recompute")
        return 0
    before = {p.name: claims_table(p) for p in claims_files()}
    times = []
    steps.append(("every chapter", [sys.executable, str(SCRIPTS / "run_notebooks.py"), "--jobs", str(args.jobs)]))
    for label, cmd in steps:
        try:
            times.append((label, run(label, cmd)))
        except subprocess.CalledProcessError as err:
            print(f"regenerate.py: {label} failed (exit code {err.returncode}); the steps before it are done: "
                  f"{', '.join(done for done, _ in times) or 'none'}", file=sys.stderr)
            return 1
    print("\n== seconds per step")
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
