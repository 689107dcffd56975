# Developer entry points. `make demo` runs the main job on the bundled defaults,
# `make test` runs the test suite; both create .venv on first use.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: demo test bench forecast-model vm-deps clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -e ".[dev,reference,train]"
	touch $(STAMP)

demo: $(STAMP)
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" bash deploy/demo.sh

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	for b in bench/bench_*.py; do $(VENV)/bin/python $$b || exit 1; done

# The shipped NARX forecaster, rebuilt from the reference drives (`make training-data`
# writes them to out/reference-drives): the exact command is in deploy/models/narx-city-bus.json.
TRAINING_DATA ?= out/reference-drives

forecast-model: $(STAMP)
	$(VENV)/bin/packtherm train --manifest $(TRAINING_DATA)/manifest.json --out deploy/models/narx-city-bus.npz

vm-deps:
	bash deploy/vcan-vm/install-deps.sh

clean:
	rm -rf $(VENV) out
