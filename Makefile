# Two entry points: `make demo` and `make test`. Both set up .venv from uv.lock on a fresh machine,
# so every dependency (torch's CPU build included) has the version and hash the lock names.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# uv bootstraps itself from PyPI at this version; the lock then pins the one it keeps.
UV_VERSION := 0.13.15
UV := $(BIN)/uv
# The tests read bags, MCAP and sensor captures and run KISS-ICP, so they need these extras too.
EXTRAS ?= --extra dev --extra ros --extra odometry --extra sensors --extra ray

.PHONY: demo test test-fast lint setup lock lock-check clean browser viewer-js docs

setup: $(STAMP)

$(STAMP): pyproject.toml uv.lock
	@# Open3D's import needs libusb; install it from Debian when it is missing.
	@dpkg -s libusb-1.0-0 >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq libusb-1.0-0 >/dev/null; }
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@test -x $(UV) || $(BIN)/pip install -q "uv==$(UV_VERSION)"
	@# --locked: refuse a lock that disagrees with pyproject.toml instead of quietly re-resolving.
	@# --compile-bytecode: the .pyc files are written once here. Where PYTHONDONTWRITEBYTECODE is
	@# set, Python never writes them itself, and every command then spent 4-11 s compiling
	@# torch's, Open3D's and our sources (benchmarks/speed.py shows the import time).
	$(UV) sync --locked --compile-bytecode $(EXTRAS) --python $(BIN)/python
	$(BIN)/python -m compileall -q src
	@touch $(STAMP)

demo: setup
	$(BIN)/panomap demo

# Every test, the slow ones too (pyproject's addopts leave out `-m slow` by default).
test: setup browser
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q --durations=20 -m "slow or not slow"

# Without the slowest tests (kill trials, the quick bench, the browser, the demo): minutes less.
test-fast: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q --durations=20 -m "not slow"

# The viewer's tests drive Debian's headless Chromium through its chromedriver (no browser
# download at run time); install both when they are missing (~50 s).
browser:
	@dpkg -s chromium chromium-driver >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq chromium chromium-driver >/dev/null; }

# Rebuild the viewer's vendored three.js bundle from npm (js/package-lock.json pins it); only
# needed when js/ changes: the bundle is committed, so installing panomap needs no Node.
viewer-js:
	cd js && npm ci --no-audit --no-fund && npm run build

# The README's figures block and docs/img/ (benchmarks/readme_figures.py): from a fresh demo run,
# or with RUN=results/latest from the one `make demo` just made.
docs: setup
	nice $(BIN)/python benchmarks/readme_figures.py $(if $(RUN),--run $(RUN))

lint: setup
	$(BIN)/ruff check .

# Refresh every pin to today's newest release that pyproject.toml's ranges admit, then run
# `make test` to see whether upstream broke anything.
lock: setup
	$(UV) lock --upgrade

lock-check: setup
	$(UV) lock --check

# Removes the environment only; results/ holds runs (the demo's included) and is kept.
clean:
	rm -rf $(VENV)
