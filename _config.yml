# Jupyter Book 1.x configuration of the aisac-teach book.
# Build (and fail on any warning):  jupyter-book build -W -n --keep-going .
title: "aisac-teach: UAV-empowered adaptable ISAC"
author: the aisac-teach contributors
copyright: "2024"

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

latex:
  latex_documents:
    targetname: aisac-teach.tex

sphinx:
  extra_extensions:
    - sphinx_exercise
    - sphinx_togglebutton
  config:
    # A failing cell fails the build (allow_errors alone still exits 0).
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    # Tables printed by the chapters are Markdown (pipe tables, math).
    nb_render_markdown_format: myst
    nb_merge_streams: true
    numfig: true
    language: en
