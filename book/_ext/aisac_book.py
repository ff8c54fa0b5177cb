"""Sphinx glue for the aisac-teach book (loaded via ``sphinx.local_extensions``).

Launch buttons (Binder, Colab) need the repository's public URL. Jupyter Book
fills ``repository.url`` with its own repository when the book gives none, so
configured launch buttons would open *jupyter-book's* repository. This extension
keeps the buttons only when a real URL is known: ``repository.url`` in
``_config.yml`` or the environment variable ``AISAC_REPOSITORY_URL`` (which wins).
Otherwise it switches them off and clears the repository URL.

It also serves ``static/aisac-widgets-config.js`` (RequireJS paths for the vendored
widget manager, and MathJax 2's ``Hub.Queue`` for ipywidgets on MathJax 3), sets the
theme's default colour mode (an empty one makes pydata-sphinx-theme log a console
error on every page) and drops the duplicate inline scripts that sphinx-thebe
registers twice (``const THEBE_JS_URL`` declared twice is a JavaScript error).
"""

from __future__ import annotations

import os

from sphinx.application import Sphinx
from sphinx.config import Config
from sphinx.util import logging

LOGGER = logging.getLogger(__name__)
JUPYTER_BOOK_DEFAULT_REPOSITORY = "https://github.com/executablebooks/jupyter-book"
LAUNCH_KEYS = ("binderhub_url", "colab_url", "jupyterhub_url", "deepnote_url", "jupyterlite_url")


def repository_url(theme_options: dict) -> str:
    """The book's repository URL, or "" when none was given."""
    url = os.environ.get("AISAC_REPOSITORY_URL", "").strip() or str(
        theme_options.get("repository_url") or ""
    ).strip()
    if url.rstrip("/") == JUPYTER_BOOK_DEFAULT_REPOSITORY:
        return ""
    return url


def guard_launch_buttons(app: Sphinx, config: Config) -> None:
    opts = config.html_theme_options
    url = repository_url(opts)
    if url:
        opts["repository_url"] = url
        return
    launch = dict(opts.get("launch_buttons") or {})
    if any(launch.get(key) for key in LAUNCH_KEYS):
        LOGGER.info("[aisac_book] no repository URL: Binder/Colab launch buttons are off")
    for key in LAUNCH_KEYS:
        launch[key] = ""
    launch["thebe"] = False
    opts["launch_buttons"] = launch
    opts["repository_url"] = ""


def add_static_and_theme_defaults(app: Sphinx, config: Config) -> None:
    static = os.path.join(os.path.dirname(os.path.abspath(__file__)), "static")
    config.html_static_path = [*config.html_static_path, static]
    # pydata-sphinx-theme reads the colour mode from the template context.
    config.html_context = {**(config.html_context or {}), "default_mode": config.html_context.get("default_mode", "light") if config.html_context else "light"}


def drop_duplicate_scripts(app: Sphinx, pagename, templatename, context, doctree) -> None:
    """Keep the first of identical <script> entries (same src, same attributes)."""
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, kept = set(), []
    for js in scripts:
        attrs = getattr(js, "attributes", {}) or {}
        # An inline script appears once with filename None and once with "".
        key = (getattr(js, "filename", None) or "", repr(sorted((k, str(v)) for k, v in attrs.items())))
        if key in seen:
            continue
        seen.add(key)
        kept.append(js)
    scripts[:] = kept


def setup(app: Sphinx) -> dict:
    # Before sphinx-book-theme reads the options (its handlers run at builder-inited).
    app.connect("config-inited", guard_launch_buttons, priority=100)
    app.connect("config-inited", add_static_and_theme_defaults, priority=100)
    # After every extension has added its per-page scripts (myst-nb, mathjax: 500).
    app.connect("html-page-context", drop_duplicate_scripts, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
