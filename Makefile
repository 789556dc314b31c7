# pmdyn: the executable edition of Sathuluri (2019). Every target calls .venv/bin/... directly,
# so nothing needs activating. Quick start: `make book`, then `make test`.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.pmdyn-installed
MATHJAX_STAMP := book/_static/mathjax/VERSION
STAGE  := tools/stage
NB     ?= book/01-introduction.ipynb

# Strict build: any Sphinx warning (-W), unresolved reference (-n) or notebook error fails it;
# --keep-going reports all the warnings of a build, not just the first.
JB_FLAGS := -W -n --keep-going
BOOK_CONFIG := _build/config/_config.yml
NBVAL := $(BIN)/python -m pytest -p no:cacheprovider --nbval --nbval-current-env \
         --nbval-sanitize-with tests/nbval_sanitize.cfg
# The portability pass runs nbval on another floating-point path of this machine: numpy without its run-time
# SIMD kernels, OpenBLAS with an older core's kernels (tools/portable_env.py says which and why).
PORTABLE := $(BIN)/python tools/portable_env.py
UNIT_MARKS := not browser and not executed and not pdf
# The unit tests and the portability pass run on JOBS pytest-xdist workers (make test JOBS=1 runs them serially);
# nbval's cells of one notebook stay in one worker, in order (--dist loadscope).
JOBS ?= 2
XDIST := $(if $(filter 1,$(JOBS)),,-n $(JOBS))
NBVAL_XDIST := $(if $(filter 1,$(JOBS)),,-n $(JOBS) --dist loadscope)
# jupyter lab refuses to run as root without this flag.
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root,)

export PYTHONUTF8 := 1
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: help venv peers mathjax scenes book pdf test unit nbval nbval-portable outputs browser chapter bench lab clean

help:
	@echo "make book     create .venv, execute every notebook, build the HTML into _build/html"
	@echo "make pdf      the whole book as one PDF, _build/pdf/pmdyn-book.pdf (after make book: no notebook runs again)"
	@echo "make test     unit tests, the strict book build and its outputs, nbval on another FP path, the browser check"
	@echo "make chapter NB=book/01-introduction.ipynb   execute and build one chapter alone"
	@echo "make lab      open the notebooks in JupyterLab"
	@echo "make bench    run the benchmarks (benchmarks/run.py, peers.py with the peers installed, targets.py)"
	@echo "make clean    remove the build outputs (keeps .venv)"

# ---- environment ---------------------------------------------------------------------------
venv: $(STAMP)

# Re-runs only when requirements.txt or pyproject.toml change.
$(STAMP): requirements.txt pyproject.toml
	@$(PYTHON) -c 'import sys; v = sys.version_info; sys.exit(0 if v >= (3, 11) else "pmdyn needs Python >= 3.11, $(PYTHON) is %d.%d: run make PYTHON=python3.11 ..." % v[:2])'
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(STAGE) "pip install" $(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet -e .
	@touch $@

# The peer engines (Pinocchio, MuJoCo): the chapters that cross-validate against them (6.3, its 3-RPR section,
# Appendix B) import them, so the book and the tests install them; benchmarks/peers.py times them.
# cmeel-boost (pulled in by pin) asks for numpy<2.4, but runs with the project's pinned numpy; re-installing the
# pin keeps every environment on the numpy that the notebooks' stored outputs were computed with.
PEERS_STAMP := $(VENV)/.pmdyn-peers-installed
peers: $(PEERS_STAMP)

$(PEERS_STAMP): $(STAMP)
	$(STAGE) "peer engines" $(BIN)/python -m pip install --quiet -e '.[peers]'
	$(BIN)/python -m pip install --quiet "$$(grep '^numpy==' requirements.txt)"
	@touch $@

# MathJax 3 from npm, copied into book/_static/mathjax (ignored by git): the book loads no CDN.
mathjax: $(MATHJAX_STAMP)

$(MATHJAX_STAMP): tools/fetch_mathjax.sh
	$(STAGE) "mathjax (npm)" tools/fetch_mathjax.sh

# The 3D scene pages are committed (book/_extra/scenes/*.html, about 50-70 KB each), so every build shows them,
# also one that renders stored outputs; the viewer bundle they share comes from the installed meshcat package.
scenes: venv
	@$(BIN)/python -c 'from pmdyn.viz import write_bundle; write_bundle("book/_extra/scenes")'

# ---- the book --------------------------------------------------------------------------------
# tools/execute.py executes every notebook afresh on JOBS workers into a notebook cache made new for this build;
# the build then reads the executions from it (its copy of _config.yml, BOOK_CONFIG, is in cache mode).
book: venv peers mathjax scenes
	rm -rf _build
	$(STAGE) "execute" $(BIN)/python tools/execute.py --jobs $(JOBS)
	PMDYN_EXECUTE_JOBS=$(JOBS) PMDYN_EXECUTED_FIGURES=$(CURDIR)/_build/executed $(STAGE) "book build" $(BIN)/jupyter-book build . --config $(BOOK_CONFIG) $(JB_FLAGS)
	@echo
	@echo "Open the book: $(CURDIR)/_build/html/index.html"

# The whole book as one PDF: the single-page HTML build on the HTML build's environment (so the notebooks executed by
# `make book` are not executed again), printed by Debian's chromium once MathJax has typeset it. See tools/pdf.py.
# Output: _build/pdf/pmdyn-book.pdf.
pdf: venv mathjax
	@test -f _build/.doctrees/environment.pickle || $(MAKE) --no-print-directory book
	$(STAGE) "pdf" $(BIN)/python tools/pdf.py $$(test -f $(BOOK_CONFIG) && echo --config $(BOOK_CONFIG))

# One chapter alone: executes only NB; the other chapters are rendered from their stored outputs, so the
# numbering, citations and cross-references are those of the full book (strict, like `make book`).
# Output: _build/chapter/_build/html. See tools/chapter.py.
chapter: venv peers mathjax scenes
	rm -rf _build/chapter
	$(STAGE) "chapter" $(BIN)/python tools/chapter.py "$(NB)"

# ---- tests -----------------------------------------------------------------------------------
# Every pytest run below fails on exit status 5 ("no tests collected") like on any other failure.
# The PDF is printed from the book build (make pdf, no notebook executed again) and checked (tests/test_pdf.py).
# Each chapter is executed twice: once by the book build, whose executions are compared with the stored outputs
# by nbval's own comparison (tests/test_executed_outputs.py), and once by nbval on another floating-point path.
test: venv peers mathjax
	$(STAGE) "unit tests" $(BIN)/python -m pytest tests/ -m "$(UNIT_MARKS)" $(XDIST)
	$(MAKE) --no-print-directory book
	$(STAGE) "stored outputs" $(BIN)/python -m pytest tests/test_executed_outputs.py -m executed
	$(MAKE) --no-print-directory pdf
	$(STAGE) "pdf check" $(BIN)/python -m pytest tests/test_pdf.py -m pdf
	$(STAGE) "nbval (portable)" $(PORTABLE) $(NBVAL) $(NBVAL_XDIST) book/
	$(STAGE) "browser check" $(BIN)/python -m pytest tests/test_browser.py -m browser $(XDIST)
	$(STAGE) "scene browser check" $(BIN)/python -m pytest tests/test_viz_browser.py -m browser

unit: venv
	$(BIN)/python -m pytest tests/ -m "$(UNIT_MARKS)" $(XDIST)

# nbval itself on this machine's own floating-point path (make test compares the book build's executions instead)
nbval: venv
	$(NBVAL) book/

nbval-portable: venv
	$(PORTABLE) $(NBVAL) $(NBVAL_XDIST) book/

# the stored outputs against the last book build's executions (after make book)
outputs: venv
	$(BIN)/python -m pytest tests/test_executed_outputs.py -m executed

browser: venv
	$(BIN)/python -m pytest tests/test_browser.py -m browser
	$(BIN)/python -m pytest tests/test_viz_browser.py -m browser

# ---- working with the project ----------------------------------------------------------------
# Kernels, formulations and the compiled path (run.py), the peer engines if `make peers` installed them
# (peers.py), then the targets of issues 8 and 17 from both records (targets.py). With THESIS_CPP_DIR set (the
# companion repository's work tree), run.py also builds and times the thesis's C++ programs in the same run
# (benchmarks/companion.py). Reports only; nothing asserts a time.
bench: venv
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/peers.py
	$(BIN)/python benchmarks/control.py
	$(BIN)/python benchmarks/targets.py

lab: venv
	$(BIN)/jupyter lab $(ROOT_FLAG) book/

clean:
	rm -rf _build book/_build .pytest_cache book/_static/mathjax .cache/npm
	find . -path ./.venv -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
