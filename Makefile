# stereonav: the two commands of the README.
#   make run   the main job (Monte Carlo of the debris-approach scenario, report in out/)
#   make test  every test: C++ on the host, aarch64 under qemu, the Cortex-M7 build, and pytest
# Each target installs what is missing (apt packages, .venv, the builds) on a fresh Debian 12.

SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
CMAKE := $(VENV)/bin/cmake
JOBS ?= $(shell nproc)
GEN := -G Ninja -DCMAKE_MAKE_PROGRAM=$(abspath $(VENV)/bin/ninja)
SETUP_STAMP := $(VENV)/.setup-stamp
PY_STAMP := build/python/.install-stamp
CORE_SRC := $(shell find flight bindings cmake -type f) CMakeLists.txt pyproject.toml

.PHONY: all run test setup build python test-host test-aarch64 build-m7 test-sanitize test-python clean profile fsw fsw-aarch64
.PHONY: worst-case

all: python

setup: $(SETUP_STAMP)
$(SETUP_STAMP): tools/setup.sh tools/apt-packages.txt tools/requirements.txt
	bash tools/setup.sh
	touch $@

# The Python package, editable (Python sources load from sim/), the extension built by
# scikit-build-core into build/python and rebuilt when flight/ or bindings/ change.
python: $(PY_STAMP)
$(PY_STAMP): $(SETUP_STAMP) $(CORE_SRC)
	CMAKE_GENERATOR=Ninja $(PY) -m pip install -q --no-build-isolation --no-deps -e . \
	  -Cbuild-dir=build/python
	@mkdir -p $(dir $@) && touch $@

run: python
	$(VENV)/bin/stereonav run debris-approach --out out/debris-approach

test: test-host test-aarch64 build-m7 test-sanitize test-python

test-host: $(SETUP_STAMP)
	$(CMAKE) -S . -B build/host $(GEN) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTEREONAV_WARNINGS_AS_ERRORS=ON
	$(CMAKE) --build build/host -j $(JOBS)
	cd build/host && ../../$(VENV)/bin/ctest --output-on-failure -j $(JOBS)

test-aarch64: $(SETUP_STAMP)
	$(CMAKE) -S . -B build/aarch64 $(GEN) -DCMAKE_BUILD_TYPE=Release \
	  -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/aarch64-linux-gnu.cmake -DSTEREONAV_WARNINGS_AS_ERRORS=ON
	$(CMAKE) --build build/aarch64 -j $(JOBS)
	cd build/aarch64 && ../../$(VENV)/bin/ctest --output-on-failure -j $(JOBS)

build-m7: $(SETUP_STAMP)
	$(CMAKE) -S . -B build/cortex-m7 $(GEN) -DCMAKE_BUILD_TYPE=MinSizeRel \
	  -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/cortex-m7.cmake -DSTEREONAV_WARNINGS_AS_ERRORS=ON
	$(CMAKE) --build build/cortex-m7 -j $(JOBS)

# The whole C++ suite under ASan + UBSan (Clang), plus the libFuzzer harnesses: the committed
# corpus replayed and a 60 s seeded fuzzing run over all harnesses (docs/robustness.md).
test-sanitize: $(SETUP_STAMP)
	CC=clang CXX=clang++ $(CMAKE) -S . -B build/sanitize $(GEN) -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DSTEREONAV_BUILD_FUZZ=ON -DSTEREONAV_FUZZ_SECONDS=60
	$(CMAKE) --build build/sanitize -j $(JOBS)
	cd build/sanitize && ../../$(VENV)/bin/ctest --output-on-failure -j $(JOBS)

# The HIL tests (tests/python/test_hil.py) drive the host and the aarch64 stereonav-fsw: both are
# built before pytest runs (a no-op after test-host and test-aarch64, which build everything).
test-python: python fsw fsw-aarch64
	$(PY) -m pytest tests/python -q

# The profile table (docs/profile.md): callgrind on the host, the qemu plugin on aarch64, M7 size
# and stack; builds its own Release trees under build/profile-*. Not part of `make test`.
profile: $(SETUP_STAMP)
	$(PY) tools/profile/profile.py

# The worst-case cost table (docs/robustness.md, issue 10 item 4): adversarial frames against the
# worst nominal frame, callgrind per estimate() call; builds build/profile-host. Not part of `make test`
# (its quick check is tests/python/test_worst_case.py). The loop table: tools/loop_bounds.py.
worst-case: $(SETUP_STAMP)
	$(PY) tools/profile/worst_case.py
	$(PY) tools/loop_bounds.py

# ---- stereonav-fsw alone (issue 9): build/host/flight/stereonav-fsw, build/aarch64/flight/stereonav-fsw ----
fsw: $(SETUP_STAMP)
	$(CMAKE) -S . -B build/host $(GEN) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTEREONAV_WARNINGS_AS_ERRORS=ON
	$(CMAKE) --build build/host -j $(JOBS) --target stereonav-fsw

fsw-aarch64: $(SETUP_STAMP)
	$(CMAKE) -S . -B build/aarch64 $(GEN) -DCMAKE_BUILD_TYPE=Release \
	  -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/aarch64-linux-gnu.cmake -DSTEREONAV_WARNINGS_AS_ERRORS=ON
	$(CMAKE) --build build/aarch64 -j $(JOBS) --target stereonav-fsw

clean:
	rm -rf build out
