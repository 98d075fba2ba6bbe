# Two commands do all the set-up on a fresh Debian machine with Python 3.11 (as root):
#   make run    builds the environment if needed, then runs the main job (twin run, the
#               seed's whole experiment) on the default scenario
#   make test   builds the environment if needed, then runs the default test suite
# and beside them:
#   make lint       ruff check .
#   make typecheck  mypy on twin and algorithms (configured in pyproject.toml, [tool.mypy])
#   make regress    the small NBV regression suite (twin regress tests/regress/quick.toml
#                   against tests/regress/quick_baseline.json; exit 3 on a regression)
#   make check      test, lint and typecheck, as .ci/run does (which also runs make regress)
VENV ?= .venv
PY ?= python3
SCENARIO ?= scenarios/tomato.toml
OUT ?= runs/tomato
export MUJOCO_GL ?= egl
export RERUN_ANALYTICS ?= 0

$(VENV)/.installed: pyproject.toml
	@dpkg -s libusb-1.0-0 >/dev/null 2>&1 || apt-get install -y -q libusb-1.0-0 \
		|| (apt-get update -q && apt-get install -y -q libusb-1.0-0)
	@# headless Chromium for the report's browser test (Debian's package); the test skips
	@# with its reason where it cannot be installed (no root, no Debian)
	@command -v chromium >/dev/null 2>&1 || apt-get install -y -q chromium \
		|| (apt-get update -q && apt-get install -y -q chromium) \
		|| echo "chromium not installed: the report's browser test will be skipped"
	$(PY) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q --upgrade pip
	$(VENV)/bin/python -m pip install -q -e '.[dev]'
	touch $@

.PHONY: setup run test test-all lint typecheck check bench regress
setup: $(VENV)/.installed

run: $(VENV)/.installed
	$(VENV)/bin/twin run $(SCENARIO) --out $(OUT)

test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest

test-all: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -m ""

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .

typecheck: $(VENV)/.installed
	$(VENV)/bin/python -m mypy

check: test lint typecheck

regress: $(VENV)/.installed
	PYTHONPATH=. $(VENV)/bin/python -m twin.cli --quiet regress tests/regress/quick.toml \
		--baseline tests/regress/quick_baseline.json --out "$$(mktemp -d)/regress"

bench: $(VENV)/.installed
	$(VENV)/bin/twin bench render $(SCENARIO) --out runs/bench_render
