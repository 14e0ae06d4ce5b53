# simrig: the two commands of the README, plus benchmarks.
#   make demo   the whole pipeline on the default scenario: teach, fit, render the dataset, train the
#               pose net (~11 min on 2 CPU cores), then 50 closed-loop trials with the learned net
#   make test   the test suite (release profile: the physics is ~150x slower unoptimised)
#   make check  rustfmt, function and file sizes (scripts/check-size.py), clippy (-D warnings)
#               and the build/test feature alignment
#   make bench  benchmarks against PyBullet and movement_primitives (creates .venv)
#   make robots the public robot descriptions the robot scenarios name (example-robot-data and
#               airo-models, PyPI); prints the exports: eval "$$(make -s robots)"

SCENARIO ?= scenarios/brass_bushing.yaml
CARGO ?= cargo
export SIMRIG_VENV ?= $(CURDIR)/.venv
export CARGO_TARGET_DIR ?= $(CURDIR)/target
BIN := $(CARGO_TARGET_DIR)/release/simrig

.PHONY: demo test check bench build deps assets robots

deps:
	@scripts/ensure-build-deps.sh

# libtorch (for the pose net) comes from the PyPI torch wheel in $(SIMRIG_VENV); see scripts/setup-libtorch.sh.
build: deps
	LT=$$(scripts/setup-libtorch.sh) && LIBTORCH=$$LT $(CARGO) build --release --locked

# A scenario that names its robot by package:// finds the installed descriptions on the search path.
demo: build
	if grep -q 'package://' $(SCENARIO); then R=$$(scripts/setup-robots.sh) && eval "$$R"; fi; \
	XDG_RUNTIME_DIR=$${XDG_RUNTIME_DIR:-/tmp} $(BIN) run $(SCENARIO)
	@echo "view: rerun recordings/brass_bushing/seed7-pvnet/run.rrd  (pip install rerun-sdk==0.36.3)"

test: deps
	scripts/run-tests.sh

check: deps
	@$(CARGO) fmt --version >/dev/null 2>&1 && $(CARGO) clippy --version >/dev/null 2>&1 || \
	  { echo "make check needs rustfmt and clippy: rustup component add rustfmt clippy" >&2; exit 1; }
	$(CARGO) fmt --check
	python3 scripts/check-size.py
	scripts/check-features.sh
	LT=$$(scripts/setup-libtorch.sh) && LIBTORCH=$$LT $(CARGO) clippy --release --all-targets --locked -- -D warnings

bench: build
	scripts/setup-python.sh >/dev/null
	LT=$$(scripts/setup-libtorch.sh) && LIBTORCH=$$LT SIMRIG_PYTHON=$(CURDIR)/.venv/bin/python $(CARGO) bench --locked

assets:
	python3 scripts/gen_assets.py

robots:
	@scripts/setup-robots.sh
