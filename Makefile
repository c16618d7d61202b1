# The README's two commands: `make run` (set up, then the main job) and
# `make test` (set up, then the whole test suite). Nothing else is needed on a
# fresh machine beyond Python >= 3.11 with its headers and a C compiler (the kernels
# field_server/kernels/_camera.c and robot_agent/kernels/_fit.c are built by the install).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-fast setup browser clean bench

$(STAMP): pyproject.toml setup.py field_server/kernels/_camera.c robot_agent/kernels/_fit.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade --quiet pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/team-runtime demo

# The monitor's page test drives Debian's headless Chromium; install it when missing
# (CI runs as root on a fresh machine; elsewhere sudo is used when present).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; }

test: $(STAMP) browser
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict --quiet
	$(BIN)/python -m pytest -q

# The quick loop while working: no multi-process and no slow tests.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not multiprocess"

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	for b in bench/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info field_server/kernels/_camera.*.so robot_agent/kernels/_fit.*.so
