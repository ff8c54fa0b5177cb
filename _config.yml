# Jupyter Book 1.x configuration of the aisac-teach book.
# Build (and fail on any warning):  jupyter-book build -W -n --keep-going .
# (run from the repository root with the package importable, e.g. `pip install -e .`;
# on a clean clone the first build runs scripts/vendor_js.sh itself, which fetches the
# pinned JavaScript from the npm registry once). PDF of the built book: scripts/pdf.sh
title: "aisac-teach: UAV-empowered adaptable ISAC"
author: the aisac-teach contributors
copyright: "2026"

only_build_toc_files: true
exclude_patterns:
  - _build
  - ".*"
  - .venv
  - README.md
  - tests
  - benchmarks
  - cache
  - assignments
  - "**.ipynb_checkpoints"
  # JavaScript vendored at build time by scripts/vendor_js.sh (served, not parsed).
  - _vendor

execute:
  # Always re-run every chapter: a change in aisac_teach must show in the book.
  execute_notebooks: force
  timeout: 300
  allow_errors: false
  stderr_output: show

parse:
  myst_enable_extensions:
    - dollarmath
    - amsmath
    - colon_fence

html:
  use_issues_button: false
  use_repository_button: false
  home_page_in_navbar: true

# Bibliography (sphinxcontrib-bibtex): cite with {cite:p}`key` / {cite:t}`key`;
# the list is on book/bibliography.md.
bibtex_bibfiles:
  - book/references.bib

# Launch buttons (Binder and Colab) on every chapter. They need the repository's
# public URL, which is not fixed yet: add it as `url:` under `repository:` below
# (or set AISAC_REPOSITORY_URL when building) and the buttons appear. Without it
# book/_ext/aisac_book.py switches them off, so that they never point at
# jupyter-book's own default repository.
repository:
  # url: <public URL of this repository>   # the one line that enables Binder/Colab
  path_to_book: ""
  branch: main
launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: https://mybinder.org
  colab_url: https://colab.research.google.com

latex:
  latex_documents:
    targetname: aisac-teach.tex

sphinx:
  extra_extensions:
    - sphinx_exercise
    - sphinx_togglebutton
    # API reference (book/api*.md): numpydoc docstrings through napoleon.
    - sphinx.ext.autodoc
    - sphinx.ext.autosummary
    - sphinx.ext.napoleon
  local_extensions:
    aisac_book: book/_ext
  config:
    # Offline pages: MathJax, RequireJS and the ipywidgets HTML manager are served
    # from the built site (_static/aisac-vendor/), copied from _vendor/static,
    # which scripts/vendor_js.sh fills (scripts/test and scripts/book run it, and
    # book/_ext/aisac_book.py runs it when the folder is missing). Not
    # under a root _static/: jupyter-book adds every js/css there to every page.
    html_static_path:
      - _vendor/static
    mathjax_path: aisac-vendor/mathjax/tex-mml-chtml.js
    nb_ipywidgets_js:
      aisac-vendor/require.js: {}
      aisac-widgets-config.js: {}
      aisac-vendor/html-manager/embed-amd.js: {}
    # A failing cell fails the build (allow_errors alone still exits 0).
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    # Tables printed by the chapters are Markdown (pipe tables, math).
    nb_render_markdown_format: myst
    nb_merge_streams: true
    numfig: true
    language: en
    # API reference: signatures without type hints and docstring types as plain
    # text (numpydoc types such as "(K, Q) complex ndarray" are prose, not targets
    # for -n); cross-references written as roles in docstrings are still checked.
    autodoc_typehints: none
    autodoc_member_order: bysource
    autosummary_generate: false
    napoleon_google_docstring: false
    napoleon_numpy_docstring: true
    napoleon_use_param: false
    napoleon_use_rtype: false
    napoleon_use_ivar: true
    # Docstring types are prose ("(K, Q) complex", "array_like"): -n checks only the
    # classes and functions of aisac_teach itself (others have no target offline).
    nitpick_ignore_regex:
      - [py:class, '(?!aisac_teach\.).*']
      - [py:func, '(os|concurrent|numpy|np|scipy|cvxpy|cp|matplotlib|plt|ipywidgets|dataclasses)\..*']
      - [py:class, '(numpy|concurrent|ipywidgets|matplotlib)\..*']
      # Internal modules (solver code, calibration) are not part of the reference:
      # docstrings may name them, the reference documents the public paths only.
      - [py:mod, 'aisac_teach\..*']
      - [py:func, 'aisac_teach\.calibration\..*']
      # Helpers of the rate-map module named in its docstrings (only its top-level
      # names are documented).
      - [py:func, '(default_cache_dir|beamforming_rate)']
      # Module references inside docstrings (``:mod:`.steps```) and names of the internal
      # modules (reproduce, trajectory.schemes, beamforming.socp): the reference documents the
      # public paths; the registries METHODS / BASELINES / SCHEMES are dicts described in
      # book/api.md and CONTRIBUTING.md.
      - [py:mod, '.*']
      - [py:func, 'aisac_teach\.(reproduce|trajectory\.schemes)\..*']
      - [py:func, '(rate_map|_sensing_point)']
      - [py:class, 'aisac_teach\.beamforming\.socp\..*']
      - [py:data, '(aisac_teach\.trajectory\.)?SCHEMES']
      - [py:obj, 'aisac_teach\.(beamforming\.BASELINES|trajectory\.SCHEMES)']
      - [py:attr, 'moves']
