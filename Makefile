# Two commands set up a fresh machine of this kind (Debian, root):
#   make run    install what is missing, build in Release, run the main job
#   make test   build and run the whole test suite (Release, then ASan+UBSan)
JOBS ?= $(shell nproc)
BUILD ?= build
ASAN_BUILD ?= build-asan
# The sanitized build: -Og with line tables (-g1) compiles in 40 % less CPU
# time than -O1 (g++ 12, krbms_study: 160 s against 267 s) and still gives
# file:line in every ASan/UBSan report; its tests run in about 2 min. It
# leaves out `krbms bench` (-DKRBMS_CLI_BENCH=OFF): timings under ASan mean
# nothing, and no test runs it there.
ASAN_OPT ?= -Og -g1 -DNDEBUG
# Ninja (ninja-build, from install-deps) for a new build folder: its one job
# pool keeps both cores busy across targets. A folder configured before keeps
# its generator (CMake refuses to switch).
generator = $(if $(wildcard $(1)/CMakeCache.txt),,$(if $(shell command -v ninja),-G Ninja,))

.PHONY: run test deps build build-asan bench clean python python-bench

deps:
	@bash scripts/install-deps.sh

build: deps
	cmake -S . -B $(BUILD) $(call generator,$(BUILD)) -DCMAKE_BUILD_TYPE=Release -DKRBMS_WERROR=ON >/dev/null
	cmake --build $(BUILD) -j $(JOBS)

run: build
	./$(BUILD)/krbms reproduce --out results

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)
	cmake -S . -B $(ASAN_BUILD) $(call generator,$(ASAN_BUILD)) -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$(ASAN_OPT)" \
	  "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$(ASAN_OPT)" -DKRBMS_WERROR=ON -DKRBMS_SANITIZE=ON -DKRBMS_BUILD_BENCH=OFF \
	  -DKRBMS_CLI_BENCH=OFF >/dev/null
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && ctest --output-on-failure -j $(JOBS)

bench: build
	cmake --build $(BUILD) --target krbms_bench -j $(JOBS)
	./$(BUILD)/bench/krbms_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)

# Instructions per controller step and per ridge refit, counted by valgrind's
# callgrind on the C example (examples/firmware/callgrind.sh, docs/firmware.md).
# The NASA reader's read + calibrate benchmark (docs/nasa.md).
.PHONY: nasa-bench
nasa-bench: build
	cmake --build $(BUILD) --target krbms_nasa_bench -j $(JOBS)
	./$(BUILD)/krbms_nasa_bench --steps 50000 --format v5 --reps 5

.PHONY: callgrind
callgrind: build
	cmake --build $(BUILD) --target krbms_firmware_example_scalar -j $(JOBS)
	bash examples/firmware/callgrind.sh $(BUILD)

# libFuzzer (docs/safety.md "Fuzzing"): each target of build/fuzz/krbms_fuzz
# -- the TOML loaders, the protocol parser, the drive-cycle reader, the MAT
# v5 reader -- for FUZZ_SECONDS from the seeds in tests/fuzz/<target>/ (ctest
# runs each for 10 s in `make test`). Needs clang++ and libclang-rt (make
# deps); without it this prints a note and succeeds.
.PHONY: fuzz
FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?= toml protocol drive_cycle mat
fuzz: build
	@if [ -x $(BUILD)/fuzz/krbms_fuzz ]; then \
	  for t in $(FUZZ_TARGETS); do \
	    sh tests/fuzz/run_fuzz.sh $(BUILD)/fuzz/krbms_fuzz $$t $(FUZZ_SECONDS) tests/fuzz/$$t $(BUILD)/fuzz/long-$$t || exit 1; \
	  done; \
	else \
	  echo "fuzz: clang++ with libFuzzer is not installed, skipping (apt-get install clang libclang-rt-14-dev to run it)"; \
	fi

# The Python route (docs/python.md): a virtual environment VENV of a Python
# that has NumPy, wheel and setuptools (the build tree's own, else Debian's
# /usr/bin/python3), with krbms pip-installed from this tree reusing the
# module `make build` built (seconds). ctest python.make_python_route runs the
# same script with the same arguments.
VENV ?= .venv
python: build
	bash scripts/python-env.sh $(BUILD) $(VENV)

# Python binding overheads: callback per step, simulate() from Python vs the CLI.
python-bench: build
	PYTHONPATH=$(BUILD)/python /usr/bin/python3 bench/python_bench.py --cli $(BUILD)/krbms
