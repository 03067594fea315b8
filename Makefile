# Quick start: `make demo` and `make test` on a fresh clone; both create .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint typecheck unit bench clean browser

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,solvers]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/breaker demo

lint: $(STAMP)
	$(BIN)/ruff check breaker tests benchmarks examples

typecheck: $(STAMP)
	$(BIN)/mypy breaker

unit: $(STAMP)
	$(BIN)/pytest

test: lint typecheck unit

# Headless Chromium for the browser tests (tests/test_web_*.py): Debian's package, never a
# browser downloaded by a test tool. Needs root (CI runs as root); skipped where it exists.
CHROMIUM ?= /usr/bin/chromium
browser:
	@if [ ! -x $(CHROMIUM) ]; then \
		apt-get install -y chromium || \
		{ apt-get update && apt-get install -y chromium; }; \
	fi
	@$(CHROMIUM) --version 2>/dev/null || true

bench: $(STAMP)
	for b in benchmarks/[a-z]*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
