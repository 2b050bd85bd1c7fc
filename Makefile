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
# wasm-pack builds the page's package and runs the wasm tests; it calls the
# wasm-bindgen CLI it finds on PATH ($(TOOLS)/bin, first below), which must be
# the version of wasm-bindgen in Cargo.lock.
WASM_BINDGEN_VERSION := 0.2.130
WASM_BINDGEN := $(TOOLS)/bin/wasm-bindgen
WASM_PACK_VERSION := 0.15.1
WASM_PACK := $(TOOLS)/bin/wasm-pack
# --mode no-install: wasm-pack downloads nothing (no wasm-bindgen, chromedriver or
# wasm-opt of its own); without the tools it needs it fails and says which.
WASM_PACK_TEST := $(WASM_PACK) test --mode no-install --release
WASM_TARGET := wasm32-unknown-unknown
# A Cortex-M4F, the usual robot microcontroller: the protocol crate and the
# firmware example must build for it.
FIRMWARE_TARGET := thumbv7em-none-eabihf
# The release CLI, wherever cargo builds (CARGO_TARGET_DIR when set).
QUADCTL := $(or $(CARGO_TARGET_DIR),$(ROOT)/target)/release/quadctl
CARGO ?= cargo
export PATH := $(TOOLS)/bin:$(PATH)
# Where wasm-pack would keep what it downloads (nothing, in no-install mode): not under the home folder.
export WASM_PACK_CACHE := $(TOOLS)/wasm-pack-cache

.PHONY: help run test bench wasm python setup-wasm setup-firmware setup-python setup-python-test \
        setup-chromium setup-node setup-bench-cpp test-native test-firmware test-wasm-node \
        test-wasm-chromium test-reference test-e2e test-python lint lint-js

help:
	@echo "make run    build the wasm page and serve it on http://$(HOST):$(PORT)/ (PORT=... to change)"
	@echo "make test   every test: native, firmware build, wasm in node and Chromium, Pinocchio reference checks, browser"
	@echo "make bench  benchmarks beside Pinocchio measured in the same run"
	@echo "make python the Python package (python/, import quadcore) built into .venv"

# ---------------------------------------------------------------- set-up

setup-wasm: $(WASM_BINDGEN) $(WASM_PACK)
	@rustup target list --installed | grep -qx $(WASM_TARGET) || rustup target add $(WASM_TARGET)
	@grep -qsx 'created 9999-12-31T00:00:00+00:00' $(WASM_PACK).stamp || \
	  printf 'created 9999-12-31T00:00:00+00:00\nversion $(WASM_PACK_VERSION)\n' > $(WASM_PACK).stamp

setup-firmware:
	@rustup target list --installed | grep -qx $(FIRMWARE_TARGET) || rustup target add $(FIRMWARE_TARGET)

# No --locked: one locked dependency of the CLI is missing from the registry mirror.
$(WASM_BINDGEN):
	$(CARGO) install --root $(TOOLS) wasm-bindgen-cli --version $(WASM_BINDGEN_VERSION)

# The stamp beside it (setup-wasm) is wasm-pack's own record of its daily check for
# a newer wasm-pack; dated in the future, the check (a network request) never runs.
$(WASM_PACK):
	$(CARGO) install --root $(TOOLS) wasm-pack --version $(WASM_PACK_VERSION) --locked

setup-python: $(VENV)/.installed
$(VENV)/.installed: tests/reference/requirements.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r tests/reference/requirements.txt
	touch $@

# The Python package's build tool, test runner and Ray (python/requirements-test.txt).
setup-python-test: $(VENV)/.installed-python-test
$(VENV)/.installed-python-test: $(VENV)/.installed python/requirements-test.txt
	$(PY) -m pip install --quiet --disable-pip-version-check -r python/requirements-test.txt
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

# www/pkg: web.js, web_bg.wasm and their .d.ts, and wasm-pack's package.json and
# .gitignore. No wasm-opt (web/Cargo.toml): it would download binaryen.
wasm: setup-wasm
	$(WASM_PACK) build web --mode no-install --target web --release --out-dir $(ROOT)/www/pkg

# The Python package (python/, `import quadcore`), compiled by maturin in release
# into the venv (editable: python/quadcore/ is the package). python/Cargo.toml pins
# features so that this reuses the quadcore that `cargo test --workspace --release`
# compiled; the note says when it did not.
python: setup-python-test
	mkdir -p target
	@built=$$(ls $${CARGO_TARGET_DIR:-target}/release/deps/quadcore-*.d 2>/dev/null | wc -l); \
	  VIRTUAL_ENV=$(VENV) $(VENV)/bin/maturin develop --release --manifest-path python/Cargo.toml 2>&1 | tee target/maturin.log; \
	  if [ "$$built" -gt 0 ] && grep -q 'Compiling quadcore v' target/maturin.log; then \
	    echo "note: maturin compiled quadcore although a release build of it was there: the core changed since, or the feature pins in python/Cargo.toml no longer match the workspace's (see there)"; \
	  fi

run: wasm
	@echo "serving the gait designer at http://$(HOST):$(PORT)/"
	cd www && python3 -m http.server $(PORT) --bind $(HOST)

# ---------------------------------------------------------------- tests

test: lint test-firmware test-native test-wasm-node test-wasm-chromium test-reference test-e2e test-python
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

# Runs the core's and the page's tests compiled to wasm (wasm-pack test runs cargo
# test with wasm-bindgen-test-runner from $(TOOLS)/bin); the count of tests that ran
# is checked, because a misconfigured runner skips everything and exits 0.
test-wasm-node: setup-wasm
	mkdir -p target
	$(WASM_PACK_TEST) --node core --test wasm_parity 2>&1 | tee target/wasm-node.log
	tests/check-wasm-count.sh target/wasm-node.log 7
	$(WASM_PACK_TEST) --node web --test wasm_api 2>&1 | tee target/wasm-node-web.log
	tests/check-wasm-count.sh target/wasm-node-web.log 9

# Debian's chromedriver, named (else wasm-pack would download one). The tests do not
# say run_in_browser (they run in node too), so WASM_BINDGEN_USE_BROWSER=1 asks for
# the browser: without it wasm-pack's --chrome skips every test and passes. Both
# crates read core/webdriver.json (headless, no sandbox as root).
WASM_CHROMIUM := WASM_BINDGEN_USE_BROWSER=1 WASM_BINDGEN_TEST_WEBDRIVER_JSON=$(ROOT)/core/webdriver.json
test-wasm-chromium: setup-wasm setup-chromium
	mkdir -p target
	$(WASM_CHROMIUM) $(WASM_PACK_TEST) --headless --chrome --chromedriver $$(command -v chromedriver) \
	  core --test wasm_parity 2>&1 | tee target/wasm-chromium.log
	tests/check-wasm-count.sh target/wasm-chromium.log 7
	$(WASM_CHROMIUM) $(WASM_PACK_TEST) --headless --chrome --chromedriver $$(command -v chromedriver) \
	  web --test wasm_api 2>&1 | tee target/wasm-chromium-web.log
	tests/check-wasm-count.sh target/wasm-chromium-web.log 9

# The MCAP logs of a sim and a bridge run are read back by the PyPI reader too.
test-reference: setup-python
	$(CARGO) build --release -p quadctl
	$(PY) tests/reference/check_dynamics.py --quadctl $(QUADCTL) --states 100
	$(PY) tests/reference/check_operational_space.py --quadctl $(QUADCTL)
	$(PY) tests/reference/check_mcap.py --quadctl $(QUADCTL)

# The Python package: dynamics against Pinocchio, plans and verdicts, the closed loop,
# a tiny search on this machine and one over a local Ray cluster that loses a node;
# quadctl search resumes the package's results file and the package quadctl's.
test-python: python
	$(CARGO) build --release -p quadctl
	cd python && QUADCTL=$(QUADCTL) $(PY) -m pytest -q tests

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
	@echo "== the trot pushed sideways (25 N s) at 64 moments through two strides: how many fall"
	$(CARGO) bench -q -p quadcore --bench pushes
	@echo "== the closed loop in the plant: quadctl sim, trot 0.5 m/s, 20 s"
	target/release/quadctl sim --gait trot --vx 0.5 --duration 20 | grep -E '"(real_time_factor|fell)"'
	@echo "== the planner's verdict against the closed loop: 210 seeded gaits and commands, 20 s each"
	target/release/quadctl agree --cases 210 --seed 1
	@echo "== the same with the point-mass loop and its verdict (the loop before the body plan)"
	target/release/quadctl agree --cases 210 --seed 1 --point-mass-loop
	@echo "== the gait search: variants per second, the presets and the best found at 0.5 and 1.0 m/s"
	tests/bench-search.sh $(QUADCTL)
	@echo "== the gait search over a local Ray cluster, 1 and 2 worker nodes, beside this machine's threads"
	$(MAKE) python
	cd python && $(PY) bench_ray.py
	@echo "== the bridge over a pseudo-terminal: 400 Hz for 30 s against the emulator"
	tests/bench-bridge.sh $(QUADCTL)
	@echo "== the same with an MCAP log (--log FILE.mcap): the lateness beside the run above"
	BENCH_LOG=mcap tests/bench-bridge.sh $(QUADCTL)
	@echo "== the cost of an MCAP log in quadctl sim: trot 0.5 m/s, 20 s, without and with --log FILE.mcap"
	tests/bench-log.sh $(QUADCTL)
	@echo "== the same core in wasm under node"
	$(WASM_PACK_TEST) --node core --test wasm_bench -- --nocapture 2>&1 | grep wasm-bench
	@echo "== the page in headless Chromium: first frame, fps, real-time factor, plan time, wasm size"
	cd www && node tests/bench.mjs
