# mecanav - top-level entry points. `make demo` and `make test` install what they need.
SHELL := /bin/bash
.DEFAULT_GOAL := help

BUILD  ?= build
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
JOBS   ?= $(shell nproc)

.PHONY: help setup venv native makefile-check host-test sanitize-test py-test test demo size bench clean

help:
	@echo "make demo   - run the main job (installs what it needs)"
	@echo "make test   - run every test (installs what it needs)"
	@echo "make size   - build the core for atmega2560, atmega32, cortex-m4; print flash/RAM"
	@echo "make bench  - benchmarks"

# --- set-up -----------------------------------------------------------------------------------
$(BUILD)/.debian-ok: tools/setup-debian.sh
	tools/setup-debian.sh
	@mkdir -p $(BUILD) && touch $@

$(VENV)/.deps-ok: pyproject.toml $(BUILD)/.debian-ok
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip setuptools wheel cffi
	$(PY) -m pip install -q -e '.[test]'
	touch $@

setup: $(VENV)/.deps-ok

# Rebuild the Python extension (the C core, plant and SIL compiled by cffi) from the current sources.
native: setup
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .

# --- tests ------------------------------------------------------------------------------------
# Nothing that set-up installs may run while make reads the makefiles (it runs before set-up on a
# fresh machine): the guard, with its self-test showing it fails on read-time pkg-config.
makefile-check:
	tools/check-makefiles.sh --self-test

host-test: setup
	cmake -S . -B $(BUILD)/host -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
	cmake --build $(BUILD)/host -j $(JOBS)
	ctest --test-dir $(BUILD)/host --output-on-failure -j $(JOBS)

sanitize-test: setup
	cmake -S . -B $(BUILD)/asan -DCMAKE_BUILD_TYPE=Debug -DMN_SANITIZE=ON > /dev/null
	cmake --build $(BUILD)/asan -j $(JOBS)
	ctest --test-dir $(BUILD)/asan --output-on-failure -j $(JOBS)

py-test: native
	$(PY) -m pytest -q tests/python

# Each area adds its targets in mk/<area>.mk and appends to TEST_TARGETS / BENCH_TARGETS there.
TEST_TARGETS  := makefile-check host-test sanitize-test size py-test
BENCH_TARGETS :=
-include $(sort $(wildcard mk/*.mk))

test: $(TEST_TARGETS)
	@echo "make test: all passed ($(TEST_TARGETS))"

bench: $(BENCH_TARGETS)

# --- cross builds -----------------------------------------------------------------------------
size: setup
	tools/size.sh $(BUILD)/size
# The boards' linked ELF files against each chip's limits (target in mk/firmware.mk).
size: size-firmware

# --- main job ---------------------------------------------------------------------------------
demo: native
	$(VENV)/bin/mecanav demo --out $(BUILD)/demo

clean:
	rm -rf $(BUILD)
