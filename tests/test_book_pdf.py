"""scripts/book_pdf.py's check: page count, titles, images, raw TeX (on small PDFs made here).

The check of the real book's PDF runs in scripts/test after scripts/pdf.sh; with
AISAC_BOOK_PDF=<file> this module checks that file too.
"""

import importlib.util
import io
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

pypdf = pytest.importorskip("pypdf")
ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("book_pdf", ROOT / "scripts" / "book_pdf.py")
book_pdf = importlib.util.module_from_spec(spec)
sys.path.insert(0, str(ROOT / "scripts"))
spec.loader.exec_module(book_pdf)


def page_pdf(text: str, image: bool = False) -> bytes:
    fig = plt.figure(figsize=(4, 3))
    fig.text(0.1, 0.5, text, usetex=False, parse_math=False)
    if image:
        fig.figimage([[0.0, 1.0], [1.0, 0.0]], 10, 10)
    buf = io.BytesIO()
    fig.savefig(buf, format="pdf")
    plt.close(fig)
    return buf.getvalue()


def make_site(tmp_path, pages_with_figures):
    site = tmp_path / "html"
    for d, fig in pages_with_figures.items():
        (site / d).parent.mkdir(parents=True, exist_ok=True)
        body = '<div class="cell_output"><img src="x.png"></div>' if fig else "<p>text</p>"
        (site / f"{d}.html").write_text(f"<html><body>{body}</body></html>")
    return site


def test_a_good_pdf_passes(tmp_path):
    site = make_site(tmp_path, {"book/a": True, "book/b": False})
    out = tmp_path / "book.pdf"
    book_pdf.merge([("book/a", "Alpha chapter", page_pdf("Alpha chapter  x = 1", image=True)),
                    ("book/b", "Beta page", page_pdf("Beta page"))], out)
    assert book_pdf.check(out, ["book/a", "book/b"], site) == []


@pytest.mark.parametrize("raw", [r"\(x^2\)", r"$$ y $$", r"\[ z \]"])
def test_raw_tex_fails(tmp_path, raw):
    site = make_site(tmp_path, {"book/a": False})
    out = tmp_path / "book.pdf"
    book_pdf.merge([("book/a", "Alpha", page_pdf(f"Alpha {raw}"))], out)
    problems = book_pdf.check(out, ["book/a"], site)
    assert any("raw TeX" in p for p in problems), problems


def test_missing_pages_titles_and_images_fail(tmp_path):
    site = make_site(tmp_path, {"book/a": True, "book/b": True})
    out = tmp_path / "book.pdf"
    book_pdf.merge([("book/a", "Alpha", page_pdf("something else"))], out)
    problems = book_pdf.check(out, ["book/a", "book/b"], site)
    assert any("1 PDF pages for 2 book pages" in p for p in problems)
    assert any("title 'Alpha' not found" in p for p in problems)
    assert any("images in the PDF" in p for p in problems)
    assert book_pdf.check(tmp_path / "none.pdf", ["book/a"], site) == [f"no PDF at {tmp_path / 'none.pdf'}"]


@pytest.mark.skipif(not os.environ.get("AISAC_BOOK_PDF"), reason="AISAC_BOOK_PDF not set (scripts/test sets it)")
def test_the_books_pdf():
    site = ROOT / "_build" / "html"
    pages = book_pdf.toc_pages(ROOT / "_toc.yml")
    assert book_pdf.check(Path(os.environ["AISAC_BOOK_PDF"]), pages, site) == []
