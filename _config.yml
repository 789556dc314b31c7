# Jupyter Book 1.x configuration (jupyter-book 1.0.4.post1, pinned in requirements.txt; 2.x ignores this file).
# The book is built from the repository top: `make book` runs `jupyter-book build . -W -n --keep-going`.
title: "Lagrangian dynamics of parallel manipulators"
author: "pmdyn contributors, after A. Sathuluri (2019)"
copyright: "2026"
logo: ""

# Sphinx reads only the files listed in _toc.yml ...
only_build_toc_files: true
# ... and never looks into these folders.
exclude_patterns:
  - .venv
  - .cache
  - .ci
  - .git
  - .pytest_cache
  - _build
  - src
  - tests
  - benchmarks
  - figures
  - tools
  - node_modules
  - book/_static
  - book/_extra
  - book/_build
  - README.md
  - "**.ipynb_checkpoints"

execute:
  # Every notebook is executed from scratch on every build: no cache can show stale outputs.
  execute_notebooks: force
  allow_errors: false
  timeout: 1800          # seconds per cell
  run_in_temp: false     # notebooks run in book/, so relative paths (../figures, _extra) work
  stderr_output: show

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - deflist
    - dollarmath
    - substitution
  myst_dmath_double_inline: true

bibtex_bibfiles:
  - references.bib

html:
  favicon: book/_static/favicon.svg
  home_page_in_navbar: true
  use_multitoc_numbering: true
  use_edit_page_button: false
  use_repository_button: false
  use_issues_button: false
  extra_footer: ""
  baseurl: ""
  analytics:
    google_analytics_id: ""
    plausible_analytics_domain: ""
    plausible_analytics_url: ""
  comments:
    hypothesis: false
    utterances: false

# No launch buttons, no Binder/Colab/Thebe: the built book makes no request outside the local server.
launch_buttons:
  notebook_interface: ""
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  deepnote_url: ""
  thebe: false

repository:
  url: ""
  path_to_book: ""
  branch: main

latex:
  latex_engine: xelatex

sphinx:
  # book/_ext on sys.path (relative to this file; tools/chapter.py keeps it so for its copy)
  local_extensions:
    pmdyn_api: book/_ext
    pmdyn_report: book/_ext
  config:
    # Jupyter Book's default extensions without sphinx_thebe: it points every page at thebe on a CDN and
    # declares THEBE_JS_URL twice per page (a console error). sphinx_comments stays (Jupyter Book always
    # sets its config) but loads nothing with hypothesis and utterances off.
    extensions:
      - sphinx_togglebutton
      - sphinx_copybutton
      - myst_nb
      - jupyter_book
      - sphinx_comments
      - sphinx_external_toc
      - sphinx.ext.intersphinx
      - sphinx_design
      - sphinx_book_theme
      - sphinxcontrib.bibtex
      - sphinx_multitoc_numbering
      # The API reference (book/api/): autodoc of the public packages, their numpy-style docstrings rendered by
      # napoleon; pmdyn_api (book/_ext) loads each package's __all__ first and lists the mechanism packages.
      - sphinx.ext.autodoc
      - sphinx.ext.napoleon
      - pmdyn_api
      # pmdyn_report (book/_ext): a "data (CSV)" link under each figure saved in this build, and each notebook
      # page's run time on this machine with how to rerun it
      - pmdyn_report
    # The theme's colour mode when the reader has not chosen one ("" logs "Got invalid theme mode").
    html_context:
      default_mode: light
    # A notebook that raises fails the build (allow_errors alone does not).
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    # Widgets would pull require.js and the widget manager from a CDN: never load them.
    nb_ipywidgets_js: {}
    # Numbered figures, tables and equations, with cross-references ({numref}, {eq}).
    numfig: true
    math_numfig: true
    numfig_secnum_depth: 1
    math_eqref_format: "({number})"
    # MathJax 3 is served from the book itself (tools/fetch_mathjax.sh copies it into book/_static/mathjax).
    mathjax_path: mathjax/tex-mml-chtml.js
    html_static_path:
      - book/_static
    html_css_files:
      - pmdyn.css
    # Standalone pages (3D scenes written by the notebooks) are copied to the root of the HTML output.
    html_extra_path:
      - book/_extra
    html_show_sourcelink: false
    html_last_updated_fmt: null   # no build date in the pages: two builds of one commit are identical
    # The API reference: numpy-style docstrings only; members in the order of __all__ (or of the source).
    napoleon_google_docstring: false
    napoleon_numpy_docstring: true
    # Types of parameters, returns and attributes are shown as written ("(K, 6) ndarray", "array_like"), not
    # turned into cross-references: the docstrings state shapes and units in words, which no target can match.
    napoleon_use_param: false
    napoleon_use_rtype: false
    napoleon_use_ivar: true
    autodoc_member_order: bysource
    autodoc_typehints: signature
    # Nitpicky (-n) without exceptions, but for two kinds of names that no target can match:
    nitpick_ignore_regex:
      # the classes of Python's standard library, numpy, sympy, scipy and meshcat in signatures: the book is built
      # offline, so no intersphinx inventory of theirs is fetched to link them
      - [py:class, "(numpy|sympy|scipy|pathlib|os|collections|typing|meshcat|matplotlib)\\..*"]
      # docstring type words of numpy-style Attributes sections, which napoleon types: shapes and kinds such as
      # "(K, 6) ndarray", "array_like", "callable", "optional", and the sizes and letters of a shape
      - [py:class, "ndarray|array_like|array-like|shape|optional|callable|sequence|path-like|\\d+|[A-Za-z]"]
      # a Raises entry "InputError (a ParameterError)": napoleon reads the parenthesis as a second exception's name
      - [py:exc, "a ParameterError"]
