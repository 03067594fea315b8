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

test: browser lint typecheck unit

# Headless Chromium for the browser tests (tests/test_web_*.py): Debian's package, never a
# browser downloaded by a test tool. `make test` installs it first on a fresh machine; that needs
# root or sudo (CI runs as root); nothing is done where it exists.
CHROMIUM ?= /usr/bin/chromium
browser:
	@if [ ! -x $(CHROMIUM) ]; then \
		SUDO=$$( [ "$$(id -u)" -eq 0 ] || echo sudo ); \
		$$SUDO apt-get install -y chromium || \
		{ $$SUDO apt-get update && $$SUDO apt-get install -y chromium; } || \
		{ echo "make browser: could not install Debian's chromium (needs root or sudo); the browser tests need $(CHROMIUM)"; exit 1; }; \
	fi
	@$(CHROMIUM) --version 2>/dev/null || true

bench: $(STAMP)
	for b in benchmarks/[a-z]*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
