"""Execute chapters in place so that they are stored with fresh outputs (what strict nbval compares).

Usage: python scripts/run_notebooks.py book/system_model.ipynb [...]   (no arguments: every book/*.ipynb)
Run it after a change in aisac_teach that changes what a chapter prints.
"""

import glob
import os
import sys
import time

import nbformat
from nbclient import NotebookClient

os.environ.setdefault("MPLBACKEND", "Agg")
paths = sys.argv[1:] or sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "book", "*.ipynb")))
for path in paths:
    nb = nbformat.read(path, as_version=4)
    t0 = time.time()
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": os.path.dirname(os.path.abspath(path))}}).execute()
    # Widget state is not stored: the book build executes the chapters and embeds it (1-2 MB a
    # chapter).  Dropped after the run: nbclient's Output-widget capture needs it while executing.
    nb.metadata.pop("widgets", None)
    nbformat.write(nb, path)
    print(f"{path}: executed in {time.time() - t0:.1f} s")
