"""Execute chapters in place so that they are stored with fresh outputs (what strict nbval compares).

Usage: python scripts/run_notebooks.py [--jobs N] book/system_model.ipynb [...]   (no paths: every book/*.ipynb)
Run it after a change in aisac_teach that changes what a chapter prints.  ``--jobs N`` runs N
chapters at once, each in its own process and kernel (every chapter, 2 jobs on the 2-core
machine: 87 s, against about 3.5 minutes one at a time); the outputs are the same (widget ids
and the split of a stream output aside, which nbval ignores or merges).
"""

import glob
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import nbformat
from nbclient import NotebookClient

from _args import pop_jobs  # scripts/ is sys.path[0] when a script runs

os.environ.setdefault("MPLBACKEND", "Agg")


def execute(path: str) -> float:
    """Execute the notebook at ``path`` in place; returns the seconds it took."""
    nb = nbformat.read(path, as_version=4)
    t0 = time.time()
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": os.path.dirname(os.path.abspath(path))}}).execute()
    # Widget state is not stored: the book build executes the chapters and embeds it (1-2 MB a
    # chapter).  Dropped after the run: nbclient's Output-widget capture needs it while executing.
    nb.metadata.pop("widgets", None)
    nbformat.write(nb, path)
    return time.time() - t0


def main(argv: list[str]) -> int:
    jobs, argv = pop_jobs(argv, 1, "run_notebooks.py")
    paths = argv or sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "book", "*.ipynb")))
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        sys.exit(f"run_notebooks.py: no such notebook: {missing[0]}")
    if jobs == 1:
        for path in paths:
            print(f"{path}: executed in {execute(path):.1f} s", flush=True)
        return 0
    failed = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(execute, p): p for p in paths}
        for fut in as_completed(futures):
            path = futures[fut]
            try:
                print(f"{path}: executed in {fut.result():.1f} s", flush=True)
            except Exception as exc:  # noqa: BLE001 -- report every failing chapter, then fail
                failed.append(path)
                print(f"{path}: FAILED: {exc}", flush=True)
    if failed:
        print(f"{len(failed)} of {len(paths)} chapters failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
