# Two commands for readers (see README.md):
#   make book   build the book into _build/html, executing every page
#   make test   unit tests, lint, every lab notebook, and the book with warnings as errors
#   make labs   the labs' student copies (nbgrader), in an nbgrader course directory
#   make lab    JupyterLab on the labs, offline (make lab STUDENT=1: on the student copies)
# Both create .venv on first use and reinstall only when pyproject.toml or constraints.txt change.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: book test unit lint notebooks labs lab book-strict browser browser-deps postgres-deps install clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[book,test,browser,tune,teach]"
	touch $(STAMP)

book: $(STAMP) labs
	$(BIN)/jupyter-book build .

# The browser test reads the book that book-strict has just built, so it runs after it
# even under make -j.
test: browser-deps postgres-deps unit lint notebooks book-strict
	$(MAKE) --no-print-directory browser

# The tuning tests start a throw-away PostgreSQL server (tests/postgres.py).
unit: $(STAMP) postgres-deps
	$(BIN)/python -m pytest -n auto --maxprocesses 2 --dist loadfile --durations=15 tests --ignore=tests/browser

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

notebooks: $(STAMP)
	$(BIN)/python -m pytest --nbmake --nbmake-timeout=900 notebooks

# The student copy of every lab, made by nbgrader's generate_assignment, in a course directory
# (_build/labs: nbgrader_config.py, source/, release/). The book's "Teaching" page links them.
LABS_DIR := _build/labs

labs: $(STAMP)
	$(BIN)/python teaching/release_labs.py --out $(LABS_DIR)

# JupyterLab on the labs in notebooks/ (with STUDENT=1, on the student copies that `make labs`
# writes, each in release/<lab>/), with teaching/jupyter_lab_config.py: nothing fetched online.
LAB_ROOT = $(if $(STUDENT),$(LABS_DIR)/release,notebooks)
# Jupyter refuses to run as root unless told (a container's root user, for one).
AS_ROOT = $(if $(filter 0,$(shell id -u)),--allow-root)

lab: $(STAMP) $(if $(STUDENT),labs)
	$(BIN)/jupyter lab --config=teaching/jupyter_lab_config.py --ServerApp.root_dir=$(LAB_ROOT) $(AS_ROOT)

# --all rebuilds and re-executes every page, so a stale build never passes.
book-strict: $(STAMP) labs
	$(BIN)/jupyter-book build --all -W --keep-going .

# Open every page of the built book (_build/html, or the directory in BOOK_HTML) in headless Chromium.
browser: $(STAMP) browser-deps
	$(BIN)/python -m pytest tests/browser

CHROMIUM_INSTALL := apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium chromium-driver

browser-deps:
	@if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		$(CHROMIUM_INSTALL); \
	else \
		echo "The browser test needs /usr/bin/chromium and /usr/bin/chromedriver. Run as root:" >&2; \
		echo "  $(CHROMIUM_INSTALL)" >&2; \
		exit 1; \
	fi

POSTGRES_INSTALL := apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y postgresql

postgres-deps:
	@if ls /usr/lib/postgresql/*/bin/pg_ctl >/dev/null 2>&1 || command -v pg_ctl >/dev/null 2>&1; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		$(POSTGRES_INSTALL); \
	else \
		echo "The tuning tests need PostgreSQL's initdb and pg_ctl. Run as root:" >&2; \
		echo "  $(POSTGRES_INSTALL)" >&2; \
		exit 1; \
	fi

clean:
	rm -rf _build
