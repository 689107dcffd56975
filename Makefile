# Developer entry points. `make demo` runs the main job on the bundled defaults, `make test`
# runs the test suite (what CI runs); each creates .venv on first use and installs only
# what its target needs.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: demo tour test test-fast bench vm-deps wheel-check training-data forecast-model clean

$(PY):
	$(PYTHON) -m venv $(VENV)

# the package alone: what the demo and a gateway need
$(VENV)/.installed-base: pyproject.toml setup.py | $(PY)
	$(VENV)/bin/pip install --quiet -e .
	touch $@

# + pytest, ruff, zenoh-cli (dev), PyBaMM, factor-analyzer (reference) and the CPU torch
# (train): what the tests use
$(VENV)/.installed-test: pyproject.toml setup.py | $(PY)
	$(VENV)/bin/pip install --quiet -e ".[dev,reference,train,mf4]"
	touch $@

demo: $(VENV)/.installed-base
	$(VENV)/bin/packtherm demo

# the offline commands on the bundled data, one after the other
tour: $(VENV)/.installed-base
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" bash tools/offline_tour.sh

test: $(VENV)/.installed-test
	$(PY) -m pytest -q

# the edit-test loop: no PyBaMM solves, no VM boots, no full identifications
test-fast: $(VENV)/.installed-test
	$(PY) -m pytest -q -m "not physics and not vm and not slow"

bench: $(VENV)/.installed-test
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

# The reference-drive set (physics-cell drives; train/val/test splits) the estimator and
# forecaster benchmarks and the shipped model use; ~25 min on 2 cores, cached by PyBaMM.
TRAINING_DATA ?= out/reference-drives
JOBS ?= 2

training-data: $(VENV)/.installed-test
	$(PY) tools/reference_drives.py --work $(TRAINING_DATA) --jobs $(JOBS)

# The shipped NARX forecaster, rebuilt from those drives: the exact command is in
# deploy/models/narx-city-bus.json.
forecast-model: $(VENV)/.installed-test
	$(VENV)/bin/packtherm train --manifest $(TRAINING_DATA)/manifest.json --out deploy/models/narx-city-bus.npz

vm-deps:
	bash tools/vcan-vm/install-deps.sh

wheel-check: $(VENV)/.installed-test
	bash tools/check_wheel.sh $(PY)

clean:
	rm -rf $(VENV) out
