"""Write the results the chapter "Does the paper's conclusion hold?" loads (book/data/claims_<preset>_<name>.json).

Usage::

    python scripts/make_claims_data.py --name printed --drops 20 --jobs 2
    python scripts/make_claims_data.py --name radar --drops 20 --jobs 2 --set sensing_model=radar
    python scripts/make_claims_data.py --name echo01 --drops 20 --jobs 2 --set echo_fraction=0.1
    python scripts/make_claims_data.py --rejudge book/data/claims_*.json   # after a change to claims.py
    python scripts/make_claims_data.py --rekey book/data/claims_*.json     # after a change to how keys are computed

It runs the figures of :mod:`aisac_teach.reproduce.experiments` (``--preset``, default
``quick``) through the usual rate-map cache (``--cache-dir``; the cache of
``python -m aisac_teach reproduce ... --cache DIR`` with the same settings makes this
cheap), evaluates :func:`aisac_teach.reproduce.claims.claims_over_drops` and writes
one JSON file with:

``claims``
    the claims over drops (``id``, ``claim``, ``verdict`` on drop 0, ``drops``, ``held``,
    ``share``, ``ci95``, ``settings``, ...).
``figures``
    the figure data (per-drop values of every curve point; Fig. 5 with the drop-0 rate maps).
``keys``
    what the chapter checks for staleness: :func:`aisac_teach.rate_map_key` of the drop-0
    maps (psi = 0, 1) of the run's scenario, and the code key of the figures.
``settings``, ``git_commit``
    the run's settings in readable form; the commit for information only.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ("fig4", "fig5", "fig6a", "fig6b", "fig7", "fig8")


def git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def stale_keys(settings) -> dict:
    """The keys a chapter compares with today's code: drop-0 rate maps and the figures' code key."""
    import aisac_teach as at
    from aisac_teach.reproduce import experiments as E
    from aisac_teach.reproduce.settings import _map_scenario, scenario_for

    sc = _map_scenario(scenario_for(settings, settings.ue_seed))
    doc = E._figure_key_doc("fig6a", settings)
    return {"rate_map_psi0": at.rate_map_key(sc, 0, settings.method),
            "rate_map_psi1": at.rate_map_key(sc, 1, settings.method),
            "figures": hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()}


def settings_for(preset: str, drops: int, method: str, model: dict):
    """The run's :class:`~aisac_teach.reproduce.experiments.Settings` (here and in ``regenerate.py``)."""
    from aisac_teach.reproduce import experiments as E

    return getattr(E.Settings, preset)(drops=drops, method=method).with_model(model)


def _write(doc: dict, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, separators=(",", ":"), allow_nan=False)
    os.replace(tmp, out)


def rejudge(path: Path) -> list[str]:
    """Judge the claims of a stored file again from its own figure data, with today's ``claims.py``.

    The figure data (and so the keys) stay as they are: ``claims.py`` is not in the keys, since
    the verdicts are computed from the stored figures, not by the code that made them.  So a
    change to how a claim is judged needs no recomputation of the maps, only this.  The file
    gains ``claims_commit``, the commit whose ``claims.py`` judged it.  Returns one line per
    claim whose verdict, verdict on the means, held or drops changed.
    """
    from aisac_teach.reproduce import claims as cl

    doc = json.loads(path.read_text())
    run = {k: doc[k] for k in ("preset", "method", "drops", "seeds", "model", "settings")}
    new = cl.claims_over_drops(doc["figures"], run)
    old = {c["id"]: c for c in doc["claims"]}
    changed = []
    for c in new:
        o = old.get(c["id"], {})
        was = tuple(o.get(k) for k in ("verdict", "verdict_mean", "held", "drops"))
        now = tuple(c[k] for k in ("verdict", "verdict_mean", "held", "drops"))
        if was != now:
            changed.append(f"{path.name} {c['id']}: drop 0 / means / held / drops {was} -> {now}")
    doc["claims"] = json.loads(json.dumps(new, allow_nan=False, default=str))
    doc["claims_commit"] = git_commit()
    _write(doc, path)
    return changed


def rekey(path: Path) -> bool:
    """Store today's :func:`stale_keys` in ``path``, its data kept; whether they changed.

    Only for a change to *how* keys are computed that changes no number, with the file fresh
    under the old keys just before it (as ``make_book_data.py --rekey``; CONTRIBUTING).
    """
    doc = json.loads(path.read_text())
    new = stale_keys(settings_for(doc["preset"], doc["drops"], doc["method"], doc["model"]))
    changed = new != doc["keys"]
    doc["keys"] = new
    _write(doc, path)
    return changed


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    # the two modes on stored files: each prints one or more lines per file
    modes = {"--rekey": lambda path: [f"{path}: {'new keys' if rekey(path) else 'keys unchanged'}"],
             "--rejudge": lambda path: rejudge(path) or [f"{path}: no verdict changed"]}
    if argv and argv[0] in modes:
        if len(argv) < 2:
            print(f"usage: make_claims_data.py {argv[0]} FILE [FILE ...]", file=sys.stderr)
            return 2
        for name in argv[1:]:
            for line in modes[argv[0]](Path(name)):
                print(line)
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", required=True, help="model label: printed, radar, ... (file claims_<preset>_<name>.json)")
    ap.add_argument("--preset", default="quick", choices=("full", "quick", "tiny"))
    ap.add_argument("--drops", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--method", default="fast")
    ap.add_argument("--set", dest="set_", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--out", default=None, help="default book/data/claims_<preset>_<name>.json")
    args = ap.parse_args(argv)

    from aisac_teach.reproduce import claims as cl
    from aisac_teach.reproduce import experiments as E
    from aisac_teach.reproduce.ratemap import default_cache_dir
    from aisac_teach.reproduce.settings import parse_set

    try:
        settings = settings_for(args.preset, args.drops, args.method, parse_set(args.set_))
    except ValueError as err:
        print(f"make_claims_data: error: {err}", file=sys.stderr)
        return 2
    cache = Path(args.cache_dir) if args.cache_dir else default_cache_dir()
    figs = {}
    with E.Executor(jobs=args.jobs, cache_dir=cache, progress=False) as ex:
        for name in FIGURES:
            print(f"[{name}]", flush=True)
            figs[name] = E.run_figure(name, settings, ex)
    run = {"preset": args.preset, "method": settings.method, "drops": settings.drops, "seeds": settings.seeds(),
           "model": settings.to_dict()["model"], "settings": settings.to_dict()}
    doc = {"format": "aisac-teach-claims-data/1", "name": args.name, **run,
           "claims": cl.claims_over_drops(figs, run), "figures": E._jsonable(figs), "keys": stale_keys(settings),
           "git_commit": git_commit()}
    out = Path(args.out) if args.out else ROOT / "book" / "data" / f"claims_{args.preset}_{args.name}.json"
    _write(doc, out)
    print(f"wrote {out} ({out.stat().st_size} bytes)")
    print(cl.claims_over_drops_markdown(doc["claims"], f"{args.name}: claims over {settings.drops} drops"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
