# quadcore: `make run` builds and serves the page, `make test` runs every test,
# `make bench` prints the benchmarks. Each target installs what it needs on a
# fresh machine (into project-local folders) and skips what is already there.

SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -ec
.DEFAULT_GOAL := help

PORT ?= 8080
HOST ?= 127.0.0.1
ROOT := $(CURDIR)
TOOLS := $(ROOT)/.tools
VENV := $(ROOT)/.venv
PY := $(VENV)/bin/python
WASM_BINDGEN_VERSION := 0.2.130
WASM_BINDGEN := $(TOOLS)/bin/wasm-bindgen
WASM_TEST_RUNNER := $(TOOLS)/bin/wasm-bindgen-test-runner
WASM_TARGET := wasm32-unknown-unknown
# A Cortex-M4F, the usual robot microcontroller: the protocol crate and the
# firmware example must build for it.
FIRMWARE_TARGET := thumbv7em-none-eabihf
# The release CLI, wherever cargo builds (CARGO_TARGET_DIR when set).
QUADCTL := $(or $(CARGO_TARGET_DIR),$(ROOT)/target)/release/quadctl
CARGO ?= cargo
export PATH := $(TOOLS)/bin:$(PATH)

.PHONY: help run test bench wasm setup-wasm setup-firmware setup-python setup-chromium setup-node \
        setup-bench-cpp test-native test-firmware test-wasm-node test-wasm-chromium test-reference \
        test-e2e lint lint-js

help:
	@echo "make run    build the wasm page and serve it on http://$(HOST):$(PORT)/ (PORT=... to change)"
	@echo "make test   every test: native, firmware build, wasm in node and Chromium, Pinocchio reference checks, browser"
	@echo "make bench  benchmarks beside Pinocchio measured in the same run"

# ---------------------------------------------------------------- set-up

setup-wasm: $(WASM_BINDGEN)
	@rustup target list --installed | grep -qx $(WASM_TARGET) || rustup target add $(WASM_TARGET)

setup-firmware:
	@rustup target list --installed | grep -qx $(FIRMWARE_TARGET) || rustup target add $(FIRMWARE_TARGET)

# No --locked: one locked dependency of the CLI is missing from the registry mirror.
$(WASM_BINDGEN):
	$(CARGO) install --root $(TOOLS) wasm-bindgen-cli --version $(WASM_BINDGEN_VERSION)

setup-python: $(VENV)/.installed
$(VENV)/.installed: tests/reference/requirements.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r tests/reference/requirements.txt
	touch $@

setup-chromium:
	@if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then \
	  apt-get update && apt-get install -y --no-install-recommends chromium chromium-driver; \
	fi

setup-node: www/node_modules/.installed
www/node_modules/.installed: www/package-lock.json
	cd www && npm ci --no-audit --no-fund
	touch $@

# ---------------------------------------------------------------- build and serve

wasm: setup-wasm
	$(CARGO) build --release --target $(WASM_TARGET) -p web
	$(WASM_BINDGEN) --target web --out-dir www/pkg $(ROOT)/target/$(WASM_TARGET)/release/web.wasm

run: wasm
	@echo "serving the gait designer at http://$(HOST):$(PORT)/"
	cd www && python3 -m http.server $(PORT) --bind $(HOST)

# ---------------------------------------------------------------- tests

test: lint test-firmware test-native test-wasm-node test-wasm-chromium test-reference test-e2e
	@echo "make test: all suites passed"

lint: setup-wasm lint-js
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	$(CARGO) clippy --release --target $(WASM_TARGET) -p quadcore -p web -- -D warnings

# Their tests run on the PC in test-native; here they build for the microcontroller,
# and the firmware example links into an image (no allocator, no std).
test-firmware: setup-firmware
	$(CARGO) build --release --target $(FIRMWARE_TARGET) -p quadproto -p quadfirmware
	$(CARGO) build --release --target $(FIRMWARE_TARGET) -p quadfirmware --features cortex-m-example --example cortex_m4f
	$(CARGO) clippy --release --target $(FIRMWARE_TARGET) -p quadproto -p quadfirmware --features quadfirmware/cortex-m-example --lib --examples -- -D warnings

# The page's JavaScript: ESLint from www/package-lock.json (www/eslint.config.js).
lint-js: setup-node
	cd www && node_modules/.bin/eslint .

# The closed-loop tests also walk a third-party robot from example-robot-data (in the venv).
test-native: setup-python
	$(CARGO) test --workspace --release

# Runs the core's tests compiled to wasm; the count of tests that ran is checked,
# because a misconfigured runner skips everything and exits 0.
test-wasm-node: setup-wasm
	mkdir -p target
	CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=$(WASM_TEST_RUNNER) \
	  $(CARGO) test --release --target $(WASM_TARGET) -p quadcore --test wasm_parity 2>&1 | tee target/wasm-node.log
	tests/check-wasm-count.sh target/wasm-node.log 7
	CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=$(WASM_TEST_RUNNER) \
	  $(CARGO) test --release --target $(WASM_TARGET) -p web --test wasm_api 2>&1 | tee target/wasm-node-web.log
	tests/check-wasm-count.sh target/wasm-node-web.log 9

# Run from core/ so the runner picks up core/webdriver.json (headless, no sandbox as root).
test-wasm-chromium: setup-wasm setup-chromium
	mkdir -p target
	cd core && CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=$(WASM_TEST_RUNNER) \
	  CHROMEDRIVER=$$(command -v chromedriver) WASM_BINDGEN_USE_BROWSER=1 \
	  $(CARGO) test --release --target $(WASM_TARGET) -p quadcore --test wasm_parity 2>&1 | tee ../target/wasm-chromium.log
	tests/check-wasm-count.sh target/wasm-chromium.log 7
	cd core && CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=$(WASM_TEST_RUNNER) \
	  CHROMEDRIVER=$$(command -v chromedriver) WASM_BINDGEN_USE_BROWSER=1 \
	  $(CARGO) test --release --target $(WASM_TARGET) -p web --test wasm_api 2>&1 | tee ../target/wasm-chromium-web.log
	tests/check-wasm-count.sh target/wasm-chromium-web.log 9

# The MCAP logs of a sim and a bridge run are read back by the PyPI reader too.
test-reference: setup-python
	$(CARGO) build --release -p quadctl
	$(PY) tests/reference/check_dynamics.py --quadctl $(QUADCTL) --states 100
	$(PY) tests/reference/check_mcap.py --quadctl $(QUADCTL)

test-e2e: wasm setup-chromium setup-node setup-python
	$(CARGO) build --release -p quadctl
	cd www && node tests/e2e.mjs

# ---------------------------------------------------------------- benchmarks

# Pinocchio is benchmarked in C++: its headers need Eigen and the urdfdom headers.
setup-bench-cpp:
	@if [ ! -d /usr/include/eigen3 ] || [ ! -d /usr/include/urdf_model ]; then \
	  apt-get update && apt-get install -y --no-install-recommends g++ libeigen3-dev liburdfdom-headers-dev; \
	fi

bench: setup-python setup-bench-cpp setup-wasm wasm setup-chromium setup-node
	$(CARGO) build --release -p quadctl
	@echo "== rigid-body dynamics: quadcore beside Pinocchio (C++), same run"
	$(PY) tests/reference/bench_dynamics.py --quadctl target/release/quadctl
	@echo "== planner: one horizon per gait preset, 0.5 m/s from standing (ms)"
	$(CARGO) bench -q -p quadcore --bench plan
	@echo "== foothold QP and swing evaluation (us)"
	$(CARGO) bench -q -p quadcore --bench plan_small
	@echo "== QP solvers: dense active set vs clarabel (us)"
	$(CARGO) bench -q -p quadcore --bench qp_solvers
	@echo "== QP solvers: DAQP (PyPI daqp) on the same problems (us)"
	$(PY) tests/reference/bench_qp.py $${CARGO_TARGET_DIR:-target}/qp_problems.json
	@echo "== whole-body controller tick (us)"
	$(CARGO) bench -q -p quadcore --bench wbc
	@echo "== the closed loop in the plant: quadctl sim, trot 0.5 m/s, 20 s"
	target/release/quadctl sim --gait trot --vx 0.5 --duration 20 | grep -E '"(real_time_factor|fell)"'
	@echo "== the planner's verdict against the closed loop: 210 seeded gaits and commands, 20 s each"
	target/release/quadctl agree --cases 210 --seed 1
	@echo "== the same, the loop tracking the body plan and the verdict judging it"
	target/release/quadctl agree --cases 210 --seed 1 --body-loop
	@echo "== the bridge over a pseudo-terminal: 400 Hz for 30 s against the emulator"
	tests/bench-bridge.sh $(QUADCTL)
	@echo "== the same with an MCAP log (--log FILE.mcap): the lateness beside the run above"
	BENCH_LOG=mcap tests/bench-bridge.sh $(QUADCTL)
	@echo "== the cost of an MCAP log in quadctl sim: trot 0.5 m/s, 20 s, without and with --log FILE.mcap"
	tests/bench-log.sh $(QUADCTL)
	@echo "== the same core in wasm under node"
	CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=$(WASM_TEST_RUNNER) \
	  $(CARGO) test --release --target $(WASM_TARGET) -p quadcore --test wasm_bench -- --nocapture 2>&1 | grep wasm-bench
	@echo "== the page in headless Chromium: first frame, fps, real-time factor, plan time, wasm size"
	cd www && node tests/bench.mjs
