# Two commands for readers (see README.md):
#   make book   build the book into _build/html, executing every page
#   make test   unit tests, lint, every lab notebook, and the book with warnings as errors
# Both create .venv on first use and reinstall only when pyproject.toml or constraints.txt change.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: book test unit lint notebooks book-strict install clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[book,test]"
	touch $(STAMP)

book: $(STAMP)
	$(BIN)/jupyter-book build .

test: unit lint notebooks book-strict

unit: $(STAMP)
	$(BIN)/python -m pytest tests

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

notebooks: $(STAMP)
	$(BIN)/python -m pytest --nbmake --nbmake-timeout=900 notebooks

# --all rebuilds and re-executes every page, so a stale build never passes.
book-strict: $(STAMP)
	$(BIN)/jupyter-book build --all -W --keep-going .

clean:
	rm -rf _build
