"""Open every page of the built book in headless Chromium, offline, and check it.

Usage:  python scripts/browser_test.py [--site _build/html] [--out _build/screenshots]
        [--chromium /usr/bin/chromium] [--only NAME ...]

The built site is served by a local http.server on 127.0.0.1 (loopback only), and
every request to any other host is blocked and counted as a failure: the pages must
work with no network (MathJax, RequireJS and the widget manager are vendored into
the site by scripts/vendor_js.sh). For each page of _toc.yml it checks:

- no JavaScript error: uncaught exceptions, console errors, failed or blocked
  requests (ALLOWED_CONSOLE_ERRORS is the allowlist for third-party noise; empty);
- no cell error output (tracebacks, stderr) on the page or in the executed notebook;
- its figures: as many loaded <img> in the cell outputs as the executed notebook
  has image outputs, and no broken image anywhere;
- math rendered: every Sphinx math element holds a MathJax container, no TeX error,
  and no "\\(" or "\\[" left in the visible text outside code;
- widgets rendered, on pages whose notebook stores widget views: every view has a
  filled widget area, none shows "Error displaying widget";
- no CDN reference in the page's HTML for the vendored libraries.

On pages with widgets it then moves every slider (keyboard on the noUiSlider handle)
and every dropdown (the next option) and fails unless the pixels of the figure shown
in that widget area change, with no JavaScript error meanwhile: the static page has
no kernel, so this checks the precomputed states of aisac_teach.explore.

It saves a full-page screenshot per page (<out>/<page>.png), one of the first widget
area where there is one (<out>/<page>-widget.png), the widget area before and after
each control move (<out>/<page>-ctl<i>-before.png, -after.png), a full-page
screenshot in the theme's dark mode (<out>/<page>-dark.png), and <out>/report.json. The last
line reads "browser test: N passed, M failed"; the exit code is 1 if any page failed.

Driven by Playwright (PyPI `playwright`) with the system Chromium: Playwright's own
browser download is neither needed nor used.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import json
import re
import sys
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import yaml

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# Console errors from third-party code that are known to be harmless. Each entry is
# a regular expression matched against the message text; keep it narrow and say why.
ALLOWED_CONSOLE_ERRORS: list[tuple[str, str]] = []
# Off-site requests that are blocked (the test runs offline) without failing the
# page, each with why losing it offline is harmless. Keep it narrow.
ALLOWED_OFFSITE: list[tuple[str, str]] = [
    (
        r"^https://maxcdn\.bootstrapcdn\.com/font-awesome/4\.4\.0/css/font-awesome\.min\.css$",
        "matplotlib's Animation.to_jshtml player links Font Awesome 4.4 for its button"
        " icons; offline the buttons keep working, only their icons are missing",
    ),
]


def allowed_offsite(url: str) -> bool:
    return any(re.search(rx, url) for rx, _why in ALLOWED_OFFSITE)
CDN_PATTERN = re.compile(
    r"""(?:src|href)=["'][^"']*(?:cdn\.jsdelivr\.net|cdnjs\.cloudflare\.com|unpkg\.com)[^"']*["']"""
)
IMAGE_MIMES = ("image/png", "image/jpeg", "image/svg+xml", "image/gif")
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


def toc_pages(toc_file: Path) -> list[str]:
    """Docnames of every page in _toc.yml, in reading order."""
    toc = yaml.safe_load(toc_file.read_text())
    pages = [toc["root"]]

    def walk(entries):
        for entry in entries or []:
            if "file" in entry:
                pages.append(entry["file"])
            walk(entry.get("sections"))
            walk(entry.get("chapters"))

    for part in toc.get("parts", []):
        walk(part.get("chapters"))
    walk(toc.get("chapters"))
    walk(toc.get("sections"))
    return pages


def notebook_expectations(executed: Path) -> dict:
    """What the executed notebook says the page must show."""
    if not executed.exists():
        return {"notebook": False, "images": 0, "widget_views": 0, "error_outputs": []}
    nb = json.loads(executed.read_text())
    images = views = 0
    errors = []
    for i, cell in enumerate(nb.get("cells", [])):
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if any(m in data for m in IMAGE_MIMES):
                images += 1
            if WIDGET_VIEW in data:
                views += 1
            if out.get("output_type") == "error":
                errors.append(f"cell {i}: {out.get('ename')}: {out.get('evalue')}")
            if out.get("output_type") == "stream" and out.get("name") == "stderr":
                errors.append(f"cell {i}: stderr: {''.join(out.get('text', ''))[:200]!r}")
    return {"notebook": True, "images": images, "widget_views": views, "error_outputs": errors}


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # no access log on stdout
        pass

    def do_GET(self):
        # Chromium asks every site for /favicon.ico by itself; the book has none.
        # Answer "no content" instead of a 404 that would show as a console error.
        if self.path == "/favicon.ico" and not (Path(self.directory) / "favicon.ico").exists():
            self.send_response(204)
            self.end_headers()
            return
        super().do_GET()


def serve(site: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    handler = functools.partial(QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}"


# Runs in the page once it has loaded: waits for MathJax, then reports what it sees.
WAIT_MATHJAX = """async () => {
  if (!window.MathJax || !document.querySelector('script[src*="mathjax"]')) return 'absent';
  for (let i = 0; i < 400 && !(MathJax.startup && MathJax.startup.promise); i++)
    await new Promise(r => setTimeout(r, 50));
  if (!(MathJax.startup && MathJax.startup.promise)) return 'not started';
  const timeout = new Promise(r => setTimeout(() => r('timed out'), 30000));
  return await Promise.race([MathJax.startup.promise.then(() => 'typeset'), timeout]);
}"""
WIDGETS_DONE = """() => {
  const views = document.querySelectorAll('script[type="application/vnd.jupyter.widget-view+json"]');
  let done = 0;
  for (const v of views) {
    const area = v.previousElementSibling;
    if (area && area.classList.contains('widget-subarea') && area.querySelector('.jupyter-widgets, [class*="widget-"]')) done++;
  }
  return views.length > 0 && done === views.length;
}"""
INSPECT = """() => {
  const outputs = document.querySelectorAll('.cell_output img');
  const imgs = Array.from(document.images);
  const views = document.querySelectorAll('script[type="application/vnd.jupyter.widget-view+json"]');
  let rendered = 0;
  for (const v of views) {
    const area = v.previousElementSibling;
    if (area && area.classList.contains('widget-subarea') && area.querySelector('.jupyter-widgets, [class*="widget-"]')) rendered++;
  }
  const maths = document.querySelectorAll('.math');
  let typeset = 0;
  for (const m of maths) if (m.querySelector('mjx-container') || m.tagName === 'MJX-CONTAINER') typeset++;
  // Visible text outside code, scripts and MathJax's own nodes.
  const skip = new Set(['PRE', 'CODE', 'SCRIPT', 'STYLE', 'MJX-CONTAINER', 'TEXTAREA', 'KBD', 'SAMP']);
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, {
    acceptNode(node) {
      for (let e = node.parentElement; e; e = e.parentElement) if (skip.has(e.tagName)) return NodeFilter.FILTER_REJECT;
      return NodeFilter.FILTER_ACCEPT;
    }
  });
  const raw = [];
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const t = n.textContent;
    const i = t.search(/\\\\[(\\[]/);
    if (i >= 0) raw.push(t.slice(Math.max(0, i - 30), i + 40));
  }
  return {
    output_images: outputs.length,
    output_images_loaded: Array.from(outputs).filter(i => i.complete && i.naturalWidth > 0).length,
    broken_images: imgs.filter(i => i.complete && i.naturalWidth === 0).map(i => i.getAttribute('src')),
    widget_views: views.length,
    widgets_rendered: rendered,
    widget_errors: Array.from(document.querySelectorAll('.jupyter-widgets'))
        .filter(e => /Error displaying widget|Could not create a view/.test(e.textContent)).length,
    math_elements: maths.length,
    math_typeset: typeset,
    math_errors: document.querySelectorAll('mjx-merror').length,
    raw_tex: raw.slice(0, 5),
    tracebacks: document.querySelectorAll('.cell_output .traceback, .cell_output .output.error').length,
    stderr: document.querySelectorAll('.cell_output .output.stderr').length,
    title: document.title,
  };
}"""


# Controls the test moves: sliders (their noUiSlider handle) and dropdowns inside widget
# areas. The explore helper's "live" toggle needs a kernel and is not a control here.
CONTROLS = """() => {
  const out = [];
  document.querySelectorAll('.widget-subarea').forEach((area, a) => {
    area.querySelectorAll('.noUi-handle, select').forEach((el, c) => {
      if (!el.offsetParent) return;                       // hidden (e.g. live-mode sliders)
      const w = el.closest('.widget-slider, .widget-dropdown, .jupyter-widgets');
      const label = w && w.querySelector('.widget-label');
      const id = `aisac-ctl-${a}-${c}`;
      el.setAttribute('data-aisac-ctl', id);
      out.push({id, area: a, kind: el.tagName === 'SELECT' ? 'dropdown' : 'slider',
                label: label ? label.textContent.trim() : '',
                at_max: el.getAttribute('aria-valuenow') !== null && el.getAttribute('aria-valuenow') === el.getAttribute('aria-valuemax'),
                options: el.tagName === 'SELECT' ? el.options.length : 0,
                selected: el.tagName === 'SELECT' ? el.selectedIndex : -1});
    });
  });
  return out;
}"""
# What the widget area shows: its visible images (bounding boxes, for screenshots)
# and the text of its visible HTML outputs.
VIEW = """(a) => {
  const area = document.querySelectorAll('.widget-subarea')[a];
  const imgs = Array.from(area.querySelectorAll('img')).filter(i => i.offsetParent && i.naturalWidth > 0);
  imgs.forEach((img, k) => img.setAttribute('data-aisac-view', String(k)));
  area.querySelectorAll('img').forEach(i => { if (!imgs.includes(i)) i.removeAttribute('data-aisac-view'); });
  const html = Array.from(area.querySelectorAll('.widget-html-content')).filter(e => e.offsetParent)
      .map(e => e.textContent).join(' | ');
  return {images: imgs.length, html};
}"""


def view_signature(page, area: int) -> tuple[bytes, str, int]:
    """Pixels of every image shown in widget area ``area`` and its visible HTML text."""
    info = page.evaluate(VIEW, area)
    pixels = b"".join(
        page.locator(f".widget-subarea >> nth={area}").locator(f'img[data-aisac-view="{k}"]').screenshot()
        for k in range(info["images"])
    )
    return pixels, info["html"], info["images"]


def move_controls(page, out: Path, name: str, js_errors: list[str]) -> list[dict]:
    """Move every slider and dropdown once; report whether the displayed figure changed.

    A slider gets ArrowRight on its handle (ArrowLeft when it sits at its maximum), a
    dropdown the next option (the previous one at the end). The figure "changed" when
    the pixels of the images shown in the same widget area differ afterwards (a mere
    new blob URL does not count). Screenshots of the widget area before and after
    every move go to <out>/<page>-ctl<i>-before.png / -after.png.
    """
    moves = []
    for i, ctl in enumerate(page.evaluate(CONTROLS)):
        area = page.locator(f".widget-subarea >> nth={ctl['area']}")
        el = page.locator(f'[data-aisac-ctl="{ctl["id"]}"]')
        el.scroll_into_view_if_needed()
        before = view_signature(page, ctl["area"])
        area.screenshot(path=str(out / f"{name}-ctl{i}-before.png"))
        n_err = len(js_errors)
        if ctl["kind"] == "slider":
            el.focus()
            key = "ArrowLeft" if ctl["at_max"] else "ArrowRight"
            el.press(key)
            how = key
        else:
            target = ctl["selected"] + 1 if ctl["selected"] + 1 < ctl["options"] else ctl["selected"] - 1
            el.select_option(index=target)
            how = f"option {ctl['selected']} -> {target}"
        after, t0 = before, time.time()
        while time.time() - t0 < 5:  # the view switches in the page (jslink); give it a moment
            page.wait_for_timeout(150)
            after = view_signature(page, ctl["area"])
            if after[2] and after[0] != before[0]:
                break
        area.screenshot(path=str(out / f"{name}-ctl{i}-after.png"))
        changed = bool(after[2]) and after[0] != before[0]
        why = "no image shown" if not after[2] else "same pixels" if not changed else ""
        moves.append({"control": ctl["label"] or ctl["id"], "kind": ctl["kind"], "how": how, "changed": changed,
                      "images": after[2], "text_changed": after[1] != before[1], "why": why,
                      "js_errors": js_errors[n_err:],
                      "screenshots": [f"{name}-ctl{i}-before.png", f"{name}-ctl{i}-after.png"]})
    return moves


def check_page(browser, base: str, site: Path, docname: str, out: Path, build: Path) -> dict:
    html_file = site / f"{docname}.html"
    result = {"page": docname, "problems": []}
    problems = result["problems"]
    if not html_file.exists():
        problems.append(f"missing page {html_file}")
        return result
    html = html_file.read_text()
    for m in CDN_PATTERN.finditer(html):
        problems.append(f"CDN reference in the HTML: {m.group(0)[:120]}")
    expect = notebook_expectations(build / "jupyter_execute" / f"{docname}.ipynb")
    result["expected"] = expect
    problems += [f"error output in the executed notebook: {e}" for e in expect["error_outputs"]]

    context = browser.new_context(viewport={"width": 1280, "height": 900}, service_workers="block")
    page = context.new_page()
    js_errors: list[str] = []
    origin = urlsplit(base).netloc

    def on_route(route):
        url = route.request.url
        if urlsplit(url).netloc == origin:
            route.continue_()
            return
        if allowed_offsite(url):
            result.setdefault("offsite_allowed", []).append(url)
        else:
            js_errors.append(f"blocked off-site request: {url}")
        route.abort()

    def on_console(msg):
        if msg.type != "error":
            return
        text = msg.text
        if any(re.search(rx, text) for rx, _why in ALLOWED_CONSOLE_ERRORS):
            return
        loc = msg.location or {}
        if allowed_offsite(loc.get("url", "")):
            return  # the load failure of an allowed off-site request, reported above
        js_errors.append(f"console error: {text} ({loc.get('url', '')}:{loc.get('lineNumber', '')})")

    page.route("**/*", on_route)
    page.on("console", on_console)
    page.on("pageerror", lambda exc: js_errors.append(f"uncaught exception: {exc}"))
    page.on(
        "requestfailed",
        lambda req: None if urlsplit(req.url).netloc != origin
        else js_errors.append(f"failed request: {req.url} ({req.failure})"),
    )
    page.on(
        "response",
        lambda resp: js_errors.append(f"HTTP {resp.status}: {resp.url}") if resp.status >= 400 else None,
    )

    t0 = time.time()
    page.goto(f"{base}/{docname}.html", wait_until="load", timeout=60_000)
    result["mathjax"] = page.evaluate(WAIT_MATHJAX)
    if expect["widget_views"] or "widget-view+json" in html:
        try:
            page.wait_for_function(WIDGETS_DONE, timeout=45_000, polling=250)
        except Exception:  # reported below from the page's state
            pass
    try:
        page.wait_for_load_state("networkidle", timeout=15_000)
    except Exception:
        pass
    seen = page.evaluate(INSPECT)
    result["seen"] = seen
    result["seconds"] = round(time.time() - t0, 1)

    if js_errors:
        problems += js_errors
    if seen["tracebacks"] or seen["stderr"]:
        problems.append(f"cell error output on the page: {seen['tracebacks']} tracebacks, {seen['stderr']} stderr")
    if seen["output_images_loaded"] < expect["images"]:
        problems.append(
            f"figures: {seen['output_images_loaded']} loaded of {expect['images']} image outputs in the notebook"
        )
    if seen["broken_images"]:
        problems.append(f"broken images: {seen['broken_images'][:5]}")
    if seen["math_typeset"] < seen["math_elements"]:
        problems.append(f"math: {seen['math_typeset']} of {seen['math_elements']} math elements typeset (MathJax: {result['mathjax']})")
    if result["mathjax"] not in ("typeset", "absent"):
        problems.append(f"MathJax {result['mathjax']}")
    if seen["math_errors"]:
        problems.append(f"math: {seen['math_errors']} TeX errors")
    if seen["raw_tex"]:
        problems.append(f"unrendered math in the text: {seen['raw_tex']}")
    if expect["widget_views"] and seen["widget_views"] < expect["widget_views"]:
        problems.append(f"widgets: {seen['widget_views']} views on the page, {expect['widget_views']} in the notebook")
    if seen["widget_views"] and seen["widgets_rendered"] < seen["widget_views"]:
        problems.append(f"widgets: {seen['widgets_rendered']} of {seen['widget_views']} rendered")
    if seen["widget_errors"]:
        problems.append(f"widgets: {seen['widget_errors']} show an error")

    name = docname.replace("/", "_")
    shot = out / f"{name}.png"
    page.screenshot(path=str(shot), full_page=True)
    result["screenshot"] = str(shot.relative_to(ROOT)) if shot.is_relative_to(ROOT) else str(shot)
    area = page.query_selector(".widget-subarea")
    if area is not None:
        area.scroll_into_view_if_needed()
        wshot = out / f"{name}-widget.png"
        area.screenshot(path=str(wshot))
        result["widget_screenshot"] = str(wshot.relative_to(ROOT)) if wshot.is_relative_to(ROOT) else str(wshot)
    if seen["widget_views"]:
        n_js = len(js_errors)  # those so far are already in problems
        moves = move_controls(page, out, name, js_errors)
        result["controls"] = moves
        problems += [f"while moving controls: {e}" for e in js_errors[n_js:]]
        if not moves:
            problems.append("widgets: no slider or dropdown to move on a page with widgets")
        for mv in moves:
            if not mv["changed"]:
                problems.append(f"control {mv['control']!r} ({mv['kind']}): the displayed figure did not change ({mv['why']})")
    # Dark mode (the theme's own switch sets these attributes on <html>).
    # Blur the moved control and go to the top first: a focused element shows the theme's
    # "skip to content" link, and a scrolled page paints its sticky header mid-screenshot.
    page.evaluate("() => { document.activeElement && document.activeElement.blur(); window.scrollTo(0, 0);"
                  " const h = document.documentElement; h.dataset.mode = 'dark'; h.dataset.theme = 'dark'; }")
    page.wait_for_timeout(300)
    dshot = out / f"{name}-dark.png"
    page.screenshot(path=str(dshot), full_page=True)
    result["dark_screenshot"] = str(dshot.relative_to(ROOT)) if dshot.is_relative_to(ROOT) else str(dshot)
    context.close()
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--site", type=Path, default=ROOT / "_build" / "html")
    ap.add_argument("--out", type=Path, default=ROOT / "_build" / "screenshots")
    ap.add_argument("--toc", type=Path, default=ROOT / "_toc.yml")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--only", nargs="*", help="docnames to check (default: every page of the toc)")
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    site = args.site.resolve()
    build = site.parent
    if not (site / "index.html").exists():
        print(f"no built site at {site}: build the book first", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    pages = args.only or toc_pages(args.toc)
    server, base = serve(site)
    results = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=CHROMIUM_ARGS)
            print(f"== browser test: {len(pages)} pages of {site} on {base}, Chromium {browser.version}, offline")
            for docname in pages:
                try:
                    res = check_page(browser, base, site, docname, args.out, build)
                except Exception as exc:  # a crash on one page is that page's failure
                    res = {"page": docname, "problems": [f"test crashed: {exc!r}"]}
                results.append(res)
                seen = res.get("seen", {})
                status = "FAIL" if res["problems"] else "ok  "
                print(
                    f"{status} {docname:32s} figures {seen.get('output_images_loaded', '-')}/"
                    f"{res.get('expected', {}).get('images', '-')}  math {seen.get('math_typeset', '-')}/"
                    f"{seen.get('math_elements', '-')}  widgets {seen.get('widgets_rendered', '-')}/"
                    f"{seen.get('widget_views', '-')}  {res.get('seconds', '-')} s"
                )
                moved = res.get("controls") or []
                if moved:
                    print(f"       controls moved: {sum(m['changed'] for m in moved)}/{len(moved)} changed the figure")
                for problem in res["problems"]:
                    print(f"       - {problem}")
                for url in sorted(set(res.get("offsite_allowed", []))):
                    print(f"       (allowed, blocked offline: {url})")
            browser.close()
    finally:
        server.shutdown()
    (args.out / "report.json").write_text(json.dumps(results, indent=1))
    failed = sum(1 for r in results if r["problems"])
    print(f"screenshots and report.json in {args.out}")
    print(f"browser test: {len(results) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
