"""Print the built book to one PDF, offline, with headless Chromium; then check it.

Usage:  python scripts/book_pdf.py [--site _build/html] [--out _build/pdf/aisac-teach.pdf]
        [--chromium /usr/bin/chromium] [--check-only]

Every page of _toc.yml, in reading order, is opened from a local http.server (the same
loopback server and offline rules as scripts/browser_test.py: no request leaves the
machine), waited for until MathJax has typeset and the widgets have rendered (so the
PDF shows the formulas and each Explore widget in its initial, precomputed state),
printed with the print stylesheet of the theme (no sidebars) to A4, and the pages are
merged with pypdf into one file with one outline entry per page of the book.

The check (also run after printing) opens the PDF with pypdf and fails unless it has
at least one PDF page per book page, every book page's title is in the text, there is
at least one image per chapter that shows figures, and no raw TeX delimiter
(\\( \\) \\[ \\] $$) survives in the extracted text. It prints the page count and size.
"""

from __future__ import annotations

import argparse
import io
import re
import sys
from pathlib import Path
from urllib.parse import urlsplit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser_test import CHROMIUM_ARGS, WAIT_MATHJAX, WIDGETS_DONE, serve, toc_pages  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RAW_TEX = re.compile(r"\\\(|\\\)|\\\[|\\\]|\$\$")


def print_pages(site: Path, pages: list[str], chromium: str) -> list[tuple[str, str, bytes]]:
    """(docname, title, PDF bytes) of every page."""
    from playwright.sync_api import sync_playwright

    server, base = serve(site)
    origin = urlsplit(base).netloc
    out = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
            context = browser.new_context(viewport={"width": 1100, "height": 1400}, service_workers="block")
            for docname in pages:
                page = context.new_page()
                # Offline: anything not served by the local server is aborted.
                page.route("**/*", lambda route: route.continue_()
                           if urlsplit(route.request.url).netloc == origin else route.abort())
                page.goto(f"{base}/{docname}.html", wait_until="load", timeout=60_000)
                page.evaluate(WAIT_MATHJAX)
                html = (site / f"{docname}.html").read_text()
                if "widget-view+json" in html:
                    try:
                        page.wait_for_function(WIDGETS_DONE, timeout=45_000, polling=250)
                    except Exception as exc:  # a page whose widgets never render must not print silently
                        raise SystemExit(f"{docname}: widgets did not render: {exc}") from exc
                try:
                    page.wait_for_load_state("networkidle", timeout=15_000)
                except Exception:
                    pass
                # Open every dropdown (solutions, hidden cells) so the print shows them.
                page.evaluate("() => document.querySelectorAll('details').forEach(d => d.open = true)")
                page.emulate_media(media="print")
                title = page.title().split("\u2014")[0].split(" - ")[0].strip() or docname
                pdf = page.pdf(format="A4", print_background=True,
                               margin={"top": "14mm", "bottom": "14mm", "left": "12mm", "right": "12mm"})
                out.append((docname, title, pdf))
                print(f"printed {docname:32s} {len(pdf) / 1e6:6.2f} MB  {title}")
                page.close()
            browser.close()
    finally:
        server.shutdown()
    return out


def merge(parts: list[tuple[str, str, bytes]], target: Path) -> None:
    from pypdf import PdfReader, PdfWriter

    writer = PdfWriter()
    for _docname, title, pdf in parts:
        start = len(writer.pages)
        writer.append(PdfReader(io.BytesIO(pdf)))
        writer.add_outline_item(title=title, page_number=start)
    writer.add_metadata({"/Title": "aisac-teach: UAV-empowered adaptable ISAC"})
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target, "wb") as f:
        writer.write(f)


def check(target: Path, pages: list[str], site: Path) -> list[str]:
    """Problems of the PDF (empty list: it passes)."""
    from pypdf import PdfReader

    if not target.exists():
        return [f"no PDF at {target}"]
    reader = PdfReader(str(target))
    problems = []
    n = len(reader.pages)
    text = "\n".join(p.extract_text() or "" for p in reader.pages)
    if n < len(pages):
        problems.append(f"{n} PDF pages for {len(pages)} book pages")
    outline = [o.title for o in reader.outline if not isinstance(o, list)]
    if len(outline) != len(pages):
        problems.append(f"{len(outline)} outline entries for {len(pages)} book pages")
    # Words as a reader sees them: whitespace collapsed, a hyphen at a line break joined.
    flat = re.sub(r"-\s+", "-", " ".join(text.split()))
    for title in outline:
        words = title.split()[:3]
        if words and " ".join(words) not in flat:
            problems.append(f"title {title!r} not found in the text")
    raw = sorted({m.group(0) for m in RAW_TEX.finditer(text)})
    if raw:
        i = RAW_TEX.search(text).start()
        problems.append(f"raw TeX delimiters in the text: {raw}, e.g. {text[max(0, i - 40):i + 40]!r}")
    images = sum(len(p.images) for p in reader.pages)
    figure_pages = sum(1 for d in pages if 'class="cell_output' in (site / f"{d}.html").read_text()
                       and "<img" in (site / f"{d}.html").read_text())
    if images < figure_pages:
        problems.append(f"{images} images in the PDF, fewer than the {figure_pages} pages with figures")
    print(f"PDF {target}: {n} pages, {target.stat().st_size / 1e6:.1f} MB, {images} images, "
          f"{len(outline)} outline entries")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--site", type=Path, default=ROOT / "_build" / "html")
    ap.add_argument("--out", type=Path, default=ROOT / "_build" / "pdf" / "aisac-teach.pdf")
    ap.add_argument("--toc", type=Path, default=ROOT / "_toc.yml")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--check-only", action="store_true", help="check an existing PDF, do not print")
    args = ap.parse_args(argv)
    site = args.site.resolve()
    pages = toc_pages(args.toc)
    if not args.check_only:
        if not (site / "index.html").exists():
            print(f"no built site at {site}: build the book first", file=sys.stderr)
            return 2
        merge(print_pages(site, pages, args.chromium), args.out)
    problems = check(args.out, pages, site)
    for p in problems:
        print(f"  - {p}")
    print("PDF check:", "FAILED" if problems else "OK")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
