"""Write the data files the book loads instead of recomputing them (book/data/).

Usage::

    python scripts/make_book_data.py [--jobs 2] [--cache-dir DIR] [--out book/data/rate_maps_default.npz]
    python scripts/make_book_data.py --rekey [--out ...]   # new keys for the stored maps, no recomputation

``book/data/rate_maps_default.npz`` holds the slot-throughput maps of the
default scenario (``at.Scenario.paper()``: 20 x 20 grid, calibrated defaults)
for psi = 0 and psi = 1, computed by the package's own :func:`aisac_teach.rate_map`
(Alg. 4 with ``method="fast"`` at every cell centre).  Next to the maps it
stores what they were computed for, so a chapter can refuse stale data:

``rates_psi0``, ``rates_psi1``
    (grid_n, grid_n) float arrays, ``[ix, iy]`` -> bit/s/Hz, ``-inf`` if infeasible.
``key_psi0``, ``key_psi1``
    :func:`aisac_teach.rate_map_key` of each map (a hash of the parameters, the
    UE and sensing positions, psi, the method, the backend and the package version).
``method``, ``version``, ``ue_seed``, ``params_json``, ``ue_positions``, ``sensing_positions``
    The inputs in readable form.
``git_commit``
    The commit of the working tree that computed them ("unknown" outside git),
    for information only: it is not part of the staleness check.

The maps go through the usual rate-map cache (``--cache-dir``, default
:func:`aisac_teach.reproduce.ratemap.default_cache_dir`), so a rerun after an interruption
resumes.  A cold run takes one to two minutes on two cores.  Rerun this script
(and re-execute ``book/trajectories.ipynb``) whenever the chapter's staleness
assertion fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import aisac_teach as at
from aisac_teach.params import CALIBRATED_UE_SEED

ROOT = Path(__file__).resolve().parent.parent
METHOD = "fast"


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return out.stdout.strip()


def build(jobs: int, cache_dir) -> dict:
    """The arrays of ``rate_maps_default.npz`` for the default scenario."""
    sc = at.Scenario.paper()
    kwargs = {} if cache_dir is None else {"cache_dir": cache_dir}
    arrays = {}
    for psi in (0, 1):
        arrays[f"rates_psi{psi}"] = at.rate_map(sc, psi, METHOD, jobs=jobs, **kwargs)
        arrays[f"key_psi{psi}"] = np.array(at.rate_map_key(sc, psi, METHOD))
    arrays.update(
        method=np.array(METHOD),
        version=np.array(at.__version__),
        ue_seed=np.array(CALIBRATED_UE_SEED),
        params_json=np.array(json.dumps(dataclasses.asdict(sc.params), sort_keys=True)),
        ue_positions=np.asarray(sc.ue_positions, dtype=float),
        sensing_positions=np.asarray(sc.sensing_positions, dtype=float),
        git_commit=np.array(git_commit()),
    )
    return arrays


def save(path: Path, arrays: dict) -> None:
    """Write atomically: a temporary file in the same folder, then os.replace."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def rekey(path: Path) -> dict:
    """Store today's :func:`aisac_teach.rate_map_key` in ``path`` beside its maps, which are kept: ``{psi: (old, new)}``.

    Only for a change to *how* keys are computed (``reproduce/cachekey.py``, the modules a key
    names) that changes no number, with the maps fresh under the old keys just before it: then the
    maps are today's results and only their labels are out of date.  A change to the code that
    computes the maps needs the recomputation (no ``--rekey``).  CONTRIBUTING, "Refreshing stored
    outputs".
    """
    with np.load(path) as stored:
        arrays = {k: stored[k] for k in stored.files}
    sc = at.Scenario.paper()
    out = {}
    for psi in (0, 1):
        new = at.rate_map_key(sc, psi, str(arrays["method"]))
        out[psi] = (str(arrays[f"key_psi{psi}"]), new)
        arrays[f"key_psi{psi}"] = np.array(new)
    save(path, arrays)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rekey", action="store_true", help="store today's keys beside the stored maps (see rekey())")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    ap.add_argument("--cache-dir", default=None, help="rate-map cache folder (default: the package's)")
    ap.add_argument("--out", type=Path, default=ROOT / "book" / "data" / "rate_maps_default.npz")
    args = ap.parse_args(argv)
    if args.rekey:
        for psi, (old, new) in rekey(args.out).items():
            print(f"psi = {psi}: key {old[:12]}... -> {new[:12]}...")
        return
    arrays = build(args.jobs, args.cache_dir)
    save(args.out, arrays)
    for psi in (0, 1):
        m = arrays[f"rates_psi{psi}"]
        ok = np.isfinite(m)
        print(f"psi = {psi}: {ok.sum()} of {m.size} cells feasible, mean {m[ok].mean():.4g} bit/s/Hz, "
              f"key {str(arrays[f'key_psi{psi}'])[:12]}...")
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
