"""Argument handling shared by the scripts that pass the rest of their command line on."""

from __future__ import annotations

import sys


def pop_jobs(argv: list[str], default: int, prog: str) -> tuple[int, list[str]]:
    """``(jobs, rest)`` from a command line that may start with ``--jobs N`` (N a positive integer)."""
    if argv[:1] != ["--jobs"]:
        return default, argv
    if len(argv) < 2 or not argv[1].isdigit() or int(argv[1]) < 1:
        sys.exit(f"{prog}: --jobs needs a positive integer")
    return int(argv[1]), argv[2:]
