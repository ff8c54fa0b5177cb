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
import os
import platform
import socket
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import urlsplit

__all__ = ["main", "build_parser"]

_PRESETS = ("full", "quick", "tiny")

#: Seconds to wait for a TCP connection to ``--scheduler`` before giving up.
SCHEDULER_CONNECT_TIMEOUT_S = 5.0


class UsageError(Exception):
    """A user error on the command line: printed as one line (the option and the fix), exit status 2."""


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))  # the CPUs this process may run on
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def check_folder(option: str, path) -> Path:
    """``path`` as a writable folder (created if missing), else a :class:`UsageError` naming ``option``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {path}: is a file, not a folder; give a folder path (it is created if missing)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):  # really write: permission bits do not tell (root, read-only mounts)
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UsageError(f"{option} {path}: cannot write there ({reason}); give a writable folder") from None
    return path


def check_jobs(jobs: int) -> int:
    """``jobs`` capped at the CPU count (with a note on stderr), else a :class:`UsageError` if below 1."""
    if jobs < 1:
        raise UsageError(f"--jobs {jobs}: must be >= 1 (1 runs in this process)")
    cpus = _cpu_count()
    if jobs > cpus:
        print(f"note: --jobs {jobs} capped at {cpus}, the CPU count of this machine "
              "(more processes than cores only slow the run down)", file=sys.stderr)
        return cpus
    return jobs


def check_scheduler(address: str, timeout_s: float = SCHEDULER_CONNECT_TIMEOUT_S) -> str:
    """``address`` if it is ``[tcp://]host:port`` and accepts a TCP connection within ``timeout_s``, else a :class:`UsageError`."""
    hint = "give tcp://HOST:PORT of a running dask scheduler (e.g. tcp://127.0.0.1:8786)"
    text = address.strip()
    parts = urlsplit(text if "://" in text else "tcp://" + text)
    try:
        host, port = parts.hostname, parts.port
    except ValueError:  # a port that is not a number in [0, 65535]
        host, port = None, None
    if parts.scheme not in ("tcp", "tls") or not host or not port or parts.path not in ("", "/"):
        raise UsageError(f"--scheduler {address!r}: not a scheduler address; {hint}")
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install distributed (or drop --scheduler)") from None
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = "no answer within %g s" % timeout_s if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise UsageError(f"--scheduler {address}: cannot connect ({reason}); start the scheduler or {hint}") from None
    return text


#: Methods that solve psi = 0 slots only (``global_opt.solve_certified`` raises for psi = 1): every
#: figure but Fig. 4 (always Alg. 4) needs psi = 1 maps, so they are refused before any cell runs.
PSI0_ONLY_METHODS = ("global",)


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


def _open_executor(executor_cls, jobs, scheduler, cache, progress):
    """The executor; a scheduler that accepts TCP but does not answer as dask is a :class:`UsageError` after 5 s."""
    if scheduler is None:
        return executor_cls(jobs=jobs, scheduler=None, cache_dir=cache, progress=progress)
    import dask

    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{SCHEDULER_CONNECT_TIMEOUT_S:g}s"}):
            return executor_cls(jobs=jobs, scheduler=scheduler, cache_dir=cache, progress=progress)
    except Exception as exc:  # noqa: BLE001 -- any failure of the handshake: not a dask scheduler at that address
        raise UsageError(f"--scheduler {scheduler}: no dask scheduler answers there ({type(exc).__name__} in the handshake); "
                         "start one (dask scheduler) or give its tcp://HOST:PORT") from None


def reproduce(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import claims as cl
    from . import experiments as E
    from . import figures as F
    from .ratemap import default_cache_dir
    from .settings import load_model_toml, parse_set, scenario_for

    if args.quick and args.preset not in (None, "quick"):
        raise UsageError(f"--quick and --preset {args.preset} name two presets: give one")
    preset = args.preset or ("quick" if args.quick else "full")
    if args.drops < 1:
        raise UsageError(f"--drops {args.drops}: must be >= 1 (the number of UE drops)")
    jobs = check_jobs(args.jobs)
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    changes = {"drops": args.drops} if args.method is None else {"drops": args.drops, "method": args.method}
    try:
        model = load_model_toml(args.config) if args.config else {}
        model.update(parse_set(args.set_))
        settings = getattr(E.Settings, preset)(**changes).with_model(model)
        # the model's values are checked where the parameters are built: build them now, so that a value
        # out of range (--set Q=0) is one line here and not a traceback from the first figure's workers
        scenario_for(settings, settings.ue_seed)
    except ValueError as err:
        raise UsageError(f"{err} (--set / --config)" if (args.set_ or args.config) else str(err)) from None
    names = list(E.FIGURES) if "all" in args.figures else list(dict.fromkeys(args.figures))
    need_psi1 = [n for n in names if n != "fig4"]
    if settings.method in PSI0_ONLY_METHODS and need_psi1:
        raise UsageError(f"--method {settings.method} solves psi = 0 slots only, and {', '.join(need_psi1)} "
                         "need psi = 1 rate maps: use --method fast or paper")
    cache = check_folder("--cache", args.cache if args.cache else default_cache_dir())
    out = check_folder("--out", args.out if args.out else Path("reproduce-results") / preset)
    progress = not args.no_progress
    figs, times = {}, {}
    t_all = time.perf_counter()
    with _open_executor(E.Executor, jobs, args.scheduler, cache, progress) as ex:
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
                      "executor": ex.kind, "jobs": jobs, "wall_time_s": times[name],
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
    """Run the command line; a user error prints one line ``aisac-teach: error: ...`` and returns 2."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == "reproduce":
            return reproduce(args)
    except UsageError as exc:
        print(f"aisac-teach: error: {exc}", file=sys.stderr)
        return 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
