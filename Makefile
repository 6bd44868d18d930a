# The two commands of the README, each doing its own set-up on a fresh clone.
#   make demo   the main job on the built-in default
#   make test   the whole test suite (Python, firmware host tests, AVR build)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Real Blender for the add-on's tests: the bpy wheel (Blender as a Python module, Python 3.11 only)
# in a virtual environment of its own, beside the project's.
BLENDER_VENV ?= .venv-blender
BLENDER_STAMP := $(BLENDER_VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
# The suite on TEST_WORKERS processes (pytest-xdist): most tests wait on processes, the pty and
# timers, so 4 share 2 cores. --dist load hands out one test at a time (a worker keeps 2 queued),
# the long ones first (tests/conftest.py), so they start together and the run ends together.
TEST_WORKERS ?= 4
PYTEST_PARALLEL := -n $(TEST_WORKERS) --dist load --maxschedchunk 1

.PHONY: demo test setup setup-test system system-test clean

demo: setup
	$(VENV)/bin/dessin demo

test: setup-test
	$(MAKE) -j2 -C firmware all test
	$(VENV)/bin/python -m pytest $(PYTEST_PARALLEL)

# What the demo runs on: the runtime packages only. The tests add theirs (.[test], Blender, Xvfb, AVR, clang).
setup: system $(STAMP)
setup-test: system-test $(STAMP) $(TEST_STAMP) $(BLENDER_STAMP)

# System packages (Debian): EGL for the demo's pictures; for the tests also the AVR cross
# compiler, Xvfb for window tests, clang for libFuzzer.
system:
	@scripts/setup-system demo
system-test:
	@scripts/setup-system test

# PYTHONWARNINGS: the editable install's only remaining notice is setuptools' information
# that a meta path finder is used (the packages live under host/ and sim/): not a problem.
$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	PYTHONWARNINGS="ignore:Editable installation" $(PY) -m pip install -q -e .
	touch $(STAMP)

$(BLENDER_STAMP):
	python3.11 -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install -q --upgrade pip
	$(BLENDER_VENV)/bin/python -m pip install -q 'bpy==5.0.*'
	touch $(BLENDER_STAMP)

$(TEST_STAMP): $(STAMP)
	PYTHONWARNINGS="ignore:Editable installation" $(PY) -m pip install -q -e '.[test]'
	touch $(TEST_STAMP)

clean:
	rm -rf $(VENV) $(BLENDER_VENV) firmware/build
