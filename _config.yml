# Jupyter Book 1.x configuration (Sphinx based; builds offline).
title: "Deep Q-Learning from CartPole to the Swing"
author: "The Deep Q-Swing authors"
copyright: "2026"
logo: ""
only_build_toc_files: true

exclude_patterns:
  - .venv
  - _build
  - notebooks
  - tests
  - benchmarks
  - README.md
  - .pytest_cache
  - .ruff_cache
  - checkpoints
  - book/_ext
  - "*.egg-info"
  - "**/.ipynb_checkpoints"

# The book's references (sphinxcontrib-bibtex, offline); cited with {cite:p}`key`.
bibtex_bibfiles:
  - references.bib

execute:
  # Every page is executed at build time; `make test` adds --all so nothing is reused.
  execute_notebooks: force
  timeout: 600            # seconds per cell
  allow_errors: false     # an exception in a cell fails the build
  stderr_output: show

repository:
  url: https://github.com/deep-q-swing/deep-q-swing
  path_to_book: ""
  branch: main

launch_buttons:
  notebook_interface: classic
  binderhub_url: "https://mybinder.org"
  colab_url: "https://colab.research.google.com"

html:
  use_repository_button: true
  use_issues_button: true
  use_download_button: true
  home_page_in_navbar: true

latex:
  latex_documents:
    targetname: book.tex

sphinx:
  # Merge the settings below into Jupyter Book's defaults instead of replacing them.
  recursive_update: true
  local_extensions:
    offline_mathjax: book/_ext
    notebook_buttons: book/_ext
    quiz: book/_ext
  extra_extensions:
    - sphinx.ext.autodoc
    - sphinx_exercise
    - sphinx.ext.napoleon
    - sphinxcontrib.bibtex
  config:
    autodoc_member_order: bysource
    autodoc_typehints: description
    napoleon_google_docstring: true
    napoleon_numpy_docstring: false
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    nb_merge_streams: true
    html_show_copyright: true
    bibtex_reference_style: author_year
    bibtex_default_style: plain
    suppress_warnings: []
    # No intersphinx and nothing else that needs the network at build time.
    intersphinx_mapping: {}
    mathjax_path: mathjax/tex-mml-chtml.js
    html_context:
      # A fresh browser profile otherwise logs "Got invalid theme mode" as a console error.
      default_mode: auto
    html_js_files: []
