"""Command line: ``python -m aisac_teach reproduce {fig4,...,fig8,all}`` (also the ``aisac-teach`` script).

Examples
--------
    python -m aisac_teach reproduce all --quick            # reduced settings, minutes on 2 cores
    python -m aisac_teach reproduce fig6a --jobs 2 --out results/
    python -m aisac_teach reproduce all --scheduler tcp://127.0.0.1:8786 --drops 5
    python -m aisac_teach reproduce all --quick --drops 20 --set echo_fraction=0.1 --config radar.toml

Each figure goes to ``<out>/<fig>.png``, ``.pdf``, ``.csv`` and ``.json`` (its
data with the settings, parameters and versions); ``all`` (or any selection)
also writes ``claims.md`` and ``claims.json`` (per claim: the verdict on drop 0, and
over the drops ``drops``, ``held``, ``share``, ``ci95`` and the settings of the run).

``--set FIELD=VALUE`` (repeatable) and ``--config FILE.toml`` change any
:class:`aisac_teach.SystemParams` field for the run (``--set`` wins over the file);
``Q``, ``N`` and ``grid_n`` set the preset's base values (figures that sweep them
still sweep).  The changes go into every record and every cache key.  A bad field or
value is a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

__all__ = ["main", "build_parser"]

_PRESETS = ("full", "quick", "tiny")


def build_parser() -> argparse.ArgumentParser:
    from ..beamforming import METHODS
    from .experiments import FIGURES

    ap = argparse.ArgumentParser(prog="aisac-teach", description="aisac-teach: reproduce Deng, Fang, Wang, Section IV")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="compute, plot and check the figures of Section IV")
    r.add_argument("figures", nargs="+", choices=FIGURES + ("all",), help="figures to reproduce, or all")
    r.add_argument("--quick", action="store_true", help="reduced settings (10 x 10 grid, Q in {4, 8}, T in {10, 20})")
    r.add_argument("--preset", choices=_PRESETS, default=None, help="full (default), quick or tiny (tests)")
    r.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    r.add_argument("--scheduler", default=None, help="address of a dask.distributed scheduler")
    r.add_argument("--cache", default=None, help="rate-map cache folder (default: aisac_teach's cache folder)")
    r.add_argument("--out", default=None, help="output folder (default reproduce-results/<preset>)")
    r.add_argument("--drops", type=int, default=1, help="Monte Carlo UE placements (default 1)")
    r.add_argument("--method", choices=tuple(METHODS), default=None,
                   help="beamforming method of the rate maps (aisac_teach.beamforming.METHODS; default fast)")
    r.add_argument("--set", dest="set_", action="append", default=[], metavar="FIELD=VALUE",
                   help="change a SystemParams field for this run (repeatable), e.g. echo_fraction=0.1")
    r.add_argument("--config", default=None, metavar="FILE.toml",
                   help="SystemParams changes from a TOML file (top-level keys or a [model] table)")
    r.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


def _versions() -> dict:
    import matplotlib
    import numpy
    import scipy

    import aisac_teach

    out = {"aisac_teach": aisac_teach.__version__, "python": platform.python_version(), "numpy": numpy.__version__,
           "scipy": scipy.__version__, "matplotlib": matplotlib.__version__}
    for mod in ("cvxpy", "clarabel", "dask", "distributed"):
        try:
            out[mod] = __import__(mod).__version__
        except Exception:  # optional or without __version__
            pass
    return out


def reproduce(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import claims as cl
    from . import experiments as E
    from . import figures as F
    from .ratemap import default_cache_dir
    from .settings import load_model_toml, parse_set

    preset = args.preset or ("quick" if args.quick else "full")
    if args.drops < 1:
        print("--drops must be >= 1", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print("--jobs must be >= 1", file=sys.stderr)
        return 2
    changes = {"drops": args.drops} if args.method is None else {"drops": args.drops, "method": args.method}
    try:
        model = load_model_toml(args.config) if args.config else {}
        model.update(parse_set(args.set_))
        settings = getattr(E.Settings, preset)(**changes).with_model(model)
    except ValueError as err:
        print(f"aisac-teach reproduce: error: {err}", file=sys.stderr)
        return 2
    names = list(E.FIGURES) if "all" in args.figures else list(dict.fromkeys(args.figures))
    cache = Path(args.cache) if args.cache else default_cache_dir()
    out = Path(args.out) if args.out else Path("reproduce-results") / preset
    out.mkdir(parents=True, exist_ok=True)
    progress = not args.no_progress
    figs, times = {}, {}
    t_all = time.perf_counter()
    with E.Executor(jobs=args.jobs, scheduler=args.scheduler, cache_dir=cache, progress=progress) as ex:
        for name in names:
            t0 = time.perf_counter()
            print(f"[{name}] computing ({preset} settings, {ex.kind} executor)", flush=True)
            data = E.run_figure(name, settings, ex)
            figs[name] = data
            fig = F.draw(name, data)
            F.save(fig, out, name)
            plt.close(fig)
            F.write_csv(name, data, out / f"{name}.csv")
            times[name] = round(time.perf_counter() - t0, 2)
            record = {"figure": name, "caption": F.CAPTIONS[name], "preset": preset, "settings": settings.to_dict(),
                      "method": data.get("method", settings.method), "model": settings.to_dict()["model"],
                      "params": dataclasses.asdict(settings.base_params()), "versions": _versions(),
                      "executor": ex.kind, "jobs": args.jobs, "wall_time_s": times[name],
                      "data": E._jsonable(data)}
            (out / f"{name}.json").write_text(json.dumps(record, indent=1, default=str))
            print(f"[{name}] wrote {out / name}.png/.pdf/.csv/.json ({times[name]} s)", flush=True)
    run = {"preset": preset, "method": settings.method, "drops": settings.drops, "seeds": settings.seeds(),
           "model": settings.to_dict()["model"], "settings": settings.to_dict()}
    claims = cl.claims_over_drops(figs, run)
    (out / "claims.json").write_text(cl.claims_json(claims))
    label = f"{preset} settings, beamforming {settings.method}, drops = {settings.drops}"
    if run["model"]:
        label += ", " + ", ".join(f"{k}={v}" for k, v in sorted(run["model"].items()))
    md = cl.claims_markdown(claims, f"Claims of Section IV ({label}): verdict on drop 0")
    md += "\n" + cl.claims_over_drops_markdown(claims, f"Claims over {settings.drops} UE drops ({label})")
    (out / "claims.md").write_text(md)
    print(md)
    print(f"total wall time {time.perf_counter() - t_all:.1f} s; results in {out}")
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "reproduce":
        return reproduce(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
