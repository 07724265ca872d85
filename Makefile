# semfuse top-level entry points. `make test` and `make demo` install missing Debian
# packages (scripts/install-deps.sh), configure, build and run.
BUILD      ?= build
ASAN_BUILD ?= build-asan
TSAN_BUILD ?= build-tsan
JOBS       ?= $(shell nproc)
PREFIX     ?= /usr/local
CMAKE_ARGS ?=

.PHONY: all deps configure build test test-asan test-tsan package-test fuzz-smoke ci demo bench install clean

all: build

deps:
	@bash scripts/install-deps.sh
	@bash scripts/install-npm-deps.sh

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_ARGS)

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j$(JOBS)

# The whole test suite (unit, real-data and command-line tests).
test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# The sanitizer builds use Ninja: they build a list of test programs, and CMake's Makefiles
# build a list of targets one after the other, each waiting for its last file (Ninja builds
# them as one graph: ASan's build took 326 s instead of 394 on 2 cores; the whole-project
# release build is as fast either way, 392 s). A build folder made by another generator loses
# its cache first (CMake refuses to switch generators in place) and is built anew.
NINJA_BUILD = grep -qs '^CMAKE_GENERATOR:INTERNAL=Ninja$$' $(1)/CMakeCache.txt || rm -rf $(1)/CMakeCache.txt $(1)/CMakeFiles; \
	cmake -G Ninja -S . -B $(1)

# The library and pipeline tests (all but the simulator's, eval's and the workflows', which are
# long under the sanitizers) under AddressSanitizer + UndefinedBehaviorSanitizer. -O1 -g1: what
# ASan recommends, and it compiles in about half the time of -O2 -g.
ASAN_FLAGS ?= -O1 -g1 -DNDEBUG
# The pipeline suite runs whole, in one process, beside ctest's run of the others: its
# fixtures simulate each flight once per process, and ctest's process per test simulated it
# for every test (267 s of the suite's tests under ASan, 101 s whole).
test-asan: deps
	$(call NINJA_BUILD,$(ASAN_BUILD)) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$(ASAN_FLAGS)" \
	  -DSEMFUSE_SANITIZE=ON -DSEMFUSE_BUILD_BENCH=OFF $(CMAKE_ARGS)
	cmake --build $(ASAN_BUILD) -j$(JOBS) --target test_core test_geometry test_io test_fusion test_mapping test_labelprop test_perception test_learning test_pipeline
	rm -f $(ASAN_BUILD)/test_pipeline.rc; export ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1; \
	  { $(ASAN_BUILD)/tests/test_pipeline > $(ASAN_BUILD)/test_pipeline.log 2>&1; echo $$? > $(ASAN_BUILD)/test_pipeline.rc; } & \
	  ctest --test-dir $(ASAN_BUILD) --output-on-failure -j$(JOBS) -L '^(core|geometry|io|fusion|mapping|labelprop|perception|learning)$$'; \
	  ctest_rc=$$?; wait; pipeline_rc=$$(cat $(ASAN_BUILD)/test_pipeline.rc); \
	  if [ "$$pipeline_rc" = 0 ]; then tail -n 2 $(ASAN_BUILD)/test_pipeline.log; else cat $(ASAN_BUILD)/test_pipeline.log; fi; \
	  echo "test-asan: ctest exit $$ctest_rc, test_pipeline exit $$pipeline_rc"; \
	  test "$$ctest_rc" = 0 && test "$$pipeline_rc" = 0

# The pipeline's threads (stages, queues, frame buffers, shared frames, the run's control)
# and the fusion under ThreadSanitizer, TBB on one thread (tests/test_utils/tsan_tbb.cpp:
# libtbb is not instrumented), with the suppressions of tests/tsan.supp (inside GDAL and
# libtbb only). The scenario suite (Flight.*) is left out: it fuses on the test's one thread.
# Each program runs whole, in one process: the pipeline suite simulates its flight once
# (ctest's process per test would simulate it for each, three times the time under TSan).
TSAN_OPTIONS_ALL = halt_on_error=1 second_deadlock_stack=1 suppressions=$(CURDIR)/tests/tsan.supp
test-tsan: deps
	$(call NINJA_BUILD,$(TSAN_BUILD)) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$(ASAN_FLAGS)" \
	  -DSEMFUSE_TSAN=ON -DSEMFUSE_BUILD_BENCH=OFF $(CMAKE_ARGS)
	cmake --build $(TSAN_BUILD) -j$(JOBS) --target test_fusion test_pipeline
	TSAN_OPTIONS="$(TSAN_OPTIONS_ALL)" $(TSAN_BUILD)/tests/test_fusion
	TSAN_OPTIONS="$(TSAN_OPTIONS_ALL)" $(TSAN_BUILD)/tests/test_pipeline --gtest_filter='-Flight.*'

# Installs into a temporary prefix, builds a consumer project with find_package(semfuse) and
# imports the installed Python module.
package-test: build
	rm -rf $(BUILD)/pkg-prefix $(BUILD)/pkg-consumer
	cmake --install $(BUILD) --prefix $(CURDIR)/$(BUILD)/pkg-prefix
	cmake -S tests/package -B $(BUILD)/pkg-consumer -DCMAKE_PREFIX_PATH=$(CURDIR)/$(BUILD)/pkg-prefix
	cmake --build $(BUILD)/pkg-consumer -j$(JOBS)
	$(BUILD)/pkg-consumer/consumer
	PYTHONPATH=$$(echo $(CURDIR)/$(BUILD)/pkg-prefix/lib/python3*/dist-packages) /usr/bin/python3 -c \
	  "import semfuse; s = semfuse.LabelSpace.semfuse15(); print('installed Python module:', semfuse.__file__, s)"

# The libFuzzer targets (every reader of outside files: MCAP, ROS 1 bags, Ouster, KITTI,
# PLY/PCD/npz, manifests, label spaces, topic mappings, maps; clang-16, ASan + UBSan) built in
# build-fuzz and run 10 s each, two at a time; scripts/fuzz.sh 600 runs them ten minutes each.
fuzz-smoke: deps
	bash scripts/fuzz.sh 10

# What CI runs (.ci/run).
ci: test test-asan test-tsan package-test fuzz-smoke

# The demo: `semfuse demo` simulates the default 10 s campus flight (OS0-128, two RGB-D
# cameras, the thermal camera; cached in demo-out/), runs the whole online pipeline on it in
# real time (the committed LiDAR network adapted to the OS0-128 by label propagation,
# simulated camera perception, cloud and image fusion, mapping), evaluates it against the
# ground truth and writes demo-out/run/report/index.html.
DEMO_DIR ?= demo-out
# Builds only the semfuse command and the libraries it links (no tests, no benchmarks).
demo: configure
	cmake --build $(BUILD) -j$(JOBS) --target semfuse
	@$(BUILD)/apps/semfuse demo --out $(DEMO_DIR)

bench: build
	$(BUILD)/bench/bench_core --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_sim --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_fusion --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_mapping --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_lidar --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_perception --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_bag --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

install: build
	cmake --install $(BUILD) --prefix $(PREFIX)

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(TSAN_BUILD)
