#!/usr/bin/env bash
# The whole book as one PDF, offline: every page of the built site (_build/html) is
# printed by headless Chromium (scripts/book_pdf.py; math typeset by the vendored
# MathJax, figures, and each Explore widget in its initial state) and merged with
# pypdf into _build/pdf/aisac-teach.pdf, then checked (page count, titles, images,
# no raw TeX). Build the book first:  jupyter-book build -W -n --keep-going .
# Usage: scripts/pdf.sh [--out FILE] [--chromium PATH]   (AISAC_CHROMIUM also works)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
python=${PYTHON:-python}
exec "$python" scripts/book_pdf.py --chromium "${AISAC_CHROMIUM:-/usr/bin/chromium}" "$@"
