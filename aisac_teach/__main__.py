"""``python -m aisac_teach``: the command line lives in :mod:`aisac_teach.reproduce.cli`."""
from aisac_teach.reproduce.cli import build_parser, main  # noqa: F401  (build_parser: old import path)
if __name__ == "__main__": raise SystemExit(main())  # noqa: E701
