# Developer entry points. `make demo` runs the main job on the bundled defaults, `make test`
# runs the test suite (what CI runs); each creates .venv on first use and installs only
# what its target needs.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: demo test test-fast bench vm-deps wheel-check training-data clean

$(PY):
	$(PYTHON) -m venv $(VENV)

# the package alone: what the demo and a gateway need
$(VENV)/.installed-base: pyproject.toml setup.py | $(PY)
	$(VENV)/bin/pip install --quiet -e .
	touch $@

# + pytest, ruff (dev) and PyBaMM, factor-analyzer (reference): what the tests use
$(VENV)/.installed-test: pyproject.toml setup.py | $(PY)
	$(VENV)/bin/pip install --quiet -e ".[dev,reference]"
	touch $@

demo: $(VENV)/.installed-base
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" bash tools/demo.sh

test: $(VENV)/.installed-test
	$(PY) -m pytest -q

# the edit-test loop: no PyBaMM solves, no VM boots, no full identifications
test-fast: $(VENV)/.installed-test
	$(PY) -m pytest -q -m "not physics and not vm and not slow"

bench: $(VENV)/.installed-test
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

vm-deps:
	bash tools/vcan-vm/install-deps.sh

wheel-check: $(VENV)/.installed-test
	bash tools/check_wheel.sh $(PY)

clean:
	rm -rf $(VENV) out
