# The two user-facing commands are `make demo` and `make test`; both build the
# virtual environment on first use (python3 -m venv + pinned pip installs).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-system typecheck bench docs results venv clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -r requirements-test.txt
	$(BIN)/pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $@

demo: $(STAMP)
	$(BIN)/python -m topomap_ros.demo $(ARGS)

# Test processes side by side (pytest-xdist; each on a DDS domain of its own): 0 runs the
# suite in this process alone.
TEST_WORKERS ?= 2

test: $(STAMP)
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
	    $(BIN)/python -m pytest -q -n $(TEST_WORKERS) test $(ARGS)

# The core's static type check (setup.cfg [mypy]; test_typing.py runs it too).
typecheck: $(STAMP)
	$(BIN)/python -m mypy $(ARGS)

# The suite against Ubuntu 24.04's library versions (a ROS install's), in a venv of its own.
SYSVENV := .venv-system
test-system: requirements-system.txt setup.py
	$(PYTHON) -m venv $(SYSVENV)
	$(SYSVENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-system.txt
	$(SYSVENV)/bin/pip install --quiet --disable-pip-version-check --no-deps -e .
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
	    $(SYSVENV)/bin/python -m pytest -q -n $(TEST_WORKERS) test $(ARGS)

# The API reference (doc/, Sphinx; rosdoc2 builds the same project) in a venv of its own,
# so the test venv has no Sphinx: doc/_build/html/index.html. Warnings are errors, and
# -n checks every cross-reference; -E rereads every page, the docstrings included.
DOCVENV := .venv-docs
DOCSTAMP := $(DOCVENV)/.installed

$(DOCSTAMP): requirements.txt requirements-docs.txt
	$(PYTHON) -m venv $(DOCVENV)
	$(DOCVENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-docs.txt
	touch $@

docs: $(DOCSTAMP)
	$(DOCVENV)/bin/python -m sphinx -b html -E -W -n --keep-going -q doc doc/_build/html
	@echo "API reference: doc/_build/html/index.html"

bench: $(STAMP)
	for f in bench/bench_*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

# Every record of results/ re-run into out/results and compared with the committed CSVs
# (about 25 min on 2 cores; ARGS="--only fig9 fig5" for a subset, see --list).
results: $(STAMP)
	$(BIN)/python tools/reproduce_results.py --out-dir out/results --check $(ARGS)

clean:
	rm -rf $(VENV) $(SYSVENV) $(DOCVENV) doc/_build build install log *.egg-info .mypy_cache
