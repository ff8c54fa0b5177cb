"""``jupyter-book build`` with the chapters executed in parallel: Sphinx's ``-j N``.

Usage: python scripts/build_book.py [--jobs N] [jupyter-book build options] PATH

Jupyter Book 1.x's command line has no ``-j``, but its ``build_sphinx`` takes ``jobs`` and
myst-nb executes each notebook while Sphinx reads it, so with N read processes N chapters
run at once (``book/_ext/aisac_book.py`` declares the two extensions that do not say whether
they are parallel-safe).  The build is otherwise exactly ``jupyter-book build`` (same options,
same output); ``--jobs`` defaults to the number of CPUs, at most 4 (the chapters that compute
rate maps use two processes of their own).  Measured on the 2-core machine, every chapter
executed: 85 s with 2 jobs against 157 s for a plain ``jupyter-book build`` in the same run
(``benchmarks/bench_book.py``, ``benchmarks/results/book_build.md``).
"""

from __future__ import annotations

import os
import sys

import jupyter_book.cli.main as jb_cli
import jupyter_book.sphinx as jb_sphinx

from _args import pop_jobs  # scripts/ is sys.path[0] when a script runs


def main(argv: list[str]) -> None:
    jobs, argv = pop_jobs(argv, min(os.cpu_count() or 1, 4), "build_book.py")
    build_sphinx = jb_sphinx.build_sphinx
    called = []

    def build_sphinx_with_jobs(*args, **kwargs):
        called.append(jobs)
        return build_sphinx(*args, **{**kwargs, "jobs": jobs})

    # the CLI imports build_sphinx from jupyter_book.sphinx when it runs
    jb_sphinx.build_sphinx = build_sphinx_with_jobs
    print(f"== jupyter-book build with {jobs} Sphinx read processes", flush=True)
    try:
        jb_cli.main(["build", *argv], standalone_mode=False)
    finally:
        jb_sphinx.build_sphinx = build_sphinx
    if not called:
        sys.exit("build_book.py: jupyter-book did not call jupyter_book.sphinx.build_sphinx (version change?)")


if __name__ == "__main__":
    main(sys.argv[1:])
