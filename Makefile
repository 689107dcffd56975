# Developer entry points. `make demo` runs the main job on the bundled defaults, `make test`
# runs the test suite (what CI runs); each creates .venv on first use and installs only
# what its target needs, at the versions of constraints.txt (tested together).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
LOCK := constraints.txt
EXTRAS := dev,reference,train,mf4,dashboard,kuksa
FAST := not physics and not vm and not slow

.PHONY: demo tour test test-fast test-latest typecheck lock bench vm-deps wheel-check \
	training-data forecast-model clean reliability soak bus-load bus-load-vm fuzz kills \
	subscribers flaps

$(PY):
	$(PYTHON) -m venv $(VENV)

# the package alone: what the demo and a gateway need
$(VENV)/.installed-base: pyproject.toml setup.py $(LOCK) | $(PY)
	$(VENV)/bin/pip install --quiet -c $(LOCK) -e .
	touch $@

# + pytest, ruff, zenoh-cli (dev), PyBaMM, factor-analyzer (reference) and the CPU torch
# (train): what the tests use
$(VENV)/.installed-test: pyproject.toml setup.py $(LOCK) | $(PY)
	$(VENV)/bin/pip install --quiet -c $(LOCK) -e ".[$(EXTRAS)]"
	touch $@

# mypy over the package as it installs (tools/typecheck.sh links the folders into place)
typecheck: $(VENV)/.installed-test
	bash tools/typecheck.sh $(CURDIR)/$(PY)

# Refresh the lock: the newest versions pyproject.toml's ranges allow today, resolved by
# pip-tools for this Python and platform. Then run `make test` and commit constraints.txt.
lock:
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet pip-tools
	.venv-lock/bin/pip-compile --quiet --upgrade --extra $(EXTRAS) --strip-extras \
		--no-emit-index-url --no-emit-find-links --output-file $(LOCK) pyproject.toml

# Drift, found before a user finds it: a fresh venv with the newest versions the ranges
# allow (no lock), and the fast suite with the physics reference tests.
test-latest:
	rm -rf .venv-latest
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/pip install --quiet --upgrade -e ".[$(EXTRAS)]"
	.venv-latest/bin/pip list --format=freeze > .venv-latest/versions.txt
	.venv-latest/bin/python -m pytest -q -m "not vm and not slow"

demo: $(VENV)/.installed-base
	$(VENV)/bin/packtherm demo

# the offline commands on the bundled data, one after the other
tour: $(VENV)/.installed-base
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" bash tools/offline_tour.sh

# two workers (pytest-xdist), a test file to each in turn: the suite waits on paced replays,
# services starting and the VM as much as it computes
PYTEST_JOBS ?= 2
test: $(VENV)/.installed-test
	$(PY) -m pytest -q -n $(PYTEST_JOBS) --dist loadfile

# the edit-test loop: no PyBaMM solves, no VM boots, no full identifications
test-fast: $(VENV)/.installed-test
	$(PY) -m pytest -q -n $(PYTEST_JOBS) --dist loadfile -m "$(FAST)"

# the cost and accuracy benches (minutes); the reliability ones below take longer
RELIABILITY_BENCHES := bench/bench_soak.py bench/bench_bus_load.py bench/bench_fuzz.py \
	bench/bench_faults.py bench/bench_subscribers.py
bench: $(VENV)/.installed-test
	for b in $(filter-out $(RELIABILITY_BENCHES),$(wildcard bench/bench_*.py)); do \
		$(PY) $$b || exit 1; done

# The long forms of issue 28's scenarios (their short forms are in `make test`), one after
# the other (all of them even when one fails; the exit status says so), each writing
# bench/results/<name>.json and printing its table; RELIABILITY.md quotes them (~35 min).
# `make soak SOAK_HOURS=6` for a shorter day (the day is cached in ~/.cache/packtherm/soak:
# building 24 h takes ~3 min).
SOAK_HOURS ?= 24
reliability: $(VENV)/.installed-test
	status=0; $(PY) bench/bench_soak.py --hours $(SOAK_HOURS) || status=1; \
	for b in $(filter-out bench/bench_soak.py,$(RELIABILITY_BENCHES)); do \
		$(PY) $$b || status=1; done; \
	$(MAKE) flaps || status=1; exit $$status

soak: $(VENV)/.installed-test
	$(PY) bench/bench_soak.py --hours $(SOAK_HOURS)

# a saturated virtual bus, ~4,000 frames/s for 10 minutes
bus-load: $(VENV)/.installed-test
	$(PY) bench/bench_bus_load.py

# the same on the real kernel SocketCAN path: vcan0 in the QEMU VM (tools/vcan-vm, as
# root), 4,000 frames/s for 10 minutes
bus-load-vm: $(VENV)/.installed-test
	$(PY) bench/bench_bus_load.py --vcan-vm

# fuzzed CAN logs and frames through the service for 10 minutes
fuzz: $(VENV)/.installed-test
	$(PY) bench/bench_fuzz.py

# kill -9 at 20 random moments under a supervisor loop
kills: $(VENV)/.installed-test
	$(PY) bench/bench_faults.py

# the CAN interface down for a second every 2.5 s for a minute (the live-faults test's long
# form; its short form flaps for 10 s)
flaps: $(VENV)/.installed-test
	FLAP_FOR_S=60 $(PY) -m pytest -q -s tests/test_service_live_faults.py -k flaps

# ten subscribers and a late joiner; tick p50/p99
subscribers: $(VENV)/.installed-test
	$(PY) bench/bench_subscribers.py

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
	rm -rf $(VENV) .venv-lock .venv-latest out
