# semfuse top-level entry points. `make test` and `make demo` install missing Debian
# packages (scripts/install-deps.sh), configure, build and run.
BUILD      ?= build
ASAN_BUILD ?= build-asan
JOBS       ?= $(shell nproc)
PREFIX     ?= /usr/local
CMAKE_ARGS ?=

.PHONY: all deps configure build test test-asan package-test ci demo bench install clean

all: build

deps:
	@bash scripts/install-deps.sh

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_ARGS)

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j$(JOBS)

# The whole test suite (unit, real-data and command-line tests).
test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# The library tests (all but the simulator, eval and pipeline suites, which are long under
# the sanitizers) under AddressSanitizer + UndefinedBehaviorSanitizer.
test-asan: deps
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSEMFUSE_SANITIZE=ON \
	  -DSEMFUSE_BUILD_BENCH=OFF $(CMAKE_ARGS)
	cmake --build $(ASAN_BUILD) -j$(JOBS) --target test_core test_geometry test_io test_fusion test_mapping test_perception test_learning
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --output-on-failure -j$(JOBS) -L '^(core|geometry|io|fusion|mapping|perception|learning)$$'

# Installs into a temporary prefix and builds a consumer project with find_package(semfuse).
package-test: build
	rm -rf $(BUILD)/pkg-prefix $(BUILD)/pkg-consumer
	cmake --install $(BUILD) --prefix $(CURDIR)/$(BUILD)/pkg-prefix
	cmake -S tests/package -B $(BUILD)/pkg-consumer -DCMAKE_PREFIX_PATH=$(CURDIR)/$(BUILD)/pkg-prefix
	cmake --build $(BUILD)/pkg-consumer -j$(JOBS)
	$(BUILD)/pkg-consumer/consumer

# What CI runs (.ci/run).
ci: test test-asan package-test

# The demo. Until the online pipeline lands (issue 7): simulate a 10 s campus flight with
# the OS0-128, two RGB-D cameras and the thermal camera (cached in demo-out/), summarise it,
# write pictures of one frame (RGB, depth, thermal after AGC, labels, range image), fuse one
# scan with its camera frames (semantic cloud, fused semantic images, point-wise IoU), and
# evaluate every 10th scan with the semantic map (IoU tables, bar charts, map.sfmap/ply), and
# run scan 60 through the committed source-trained LiDAR network with the flight's adapted
# normalisation (class image, PLY, IoU: the domain gap of Sec. 3.5).
DEMO_DIR ?= demo-out
demo: build
	@if [ ! -f $(DEMO_DIR)/campus-10s/sequence.yaml ]; then \
	  $(BUILD)/apps/semfuse simulate --world campus --seed 1 --duration 10 --out $(DEMO_DIR)/campus-10s; \
	else echo "using the cached simulation in $(DEMO_DIR)/campus-10s"; fi
	@$(BUILD)/apps/semfuse info $(DEMO_DIR)/campus-10s
	@$(BUILD)/apps/semfuse preview --sequence $(DEMO_DIR)/campus-10s --frame 60 --out $(DEMO_DIR)/pictures
	@$(BUILD)/apps/semfuse fuse --sequence $(DEMO_DIR)/campus-10s --scan 60 --out $(DEMO_DIR)/fusion
	@$(BUILD)/apps/semfuse eval --sequence $(DEMO_DIR)/campus-10s --step 10 --out $(DEMO_DIR)/eval
	@$(BUILD)/apps/semfuse lidar-stats --sequence $(DEMO_DIR)/campus-10s --every 5 --out $(DEMO_DIR)/os0_norm.yaml > /dev/null
	@$(BUILD)/apps/semfuse segment --model models/lidar/source_hdl64/best.pt --sequence $(DEMO_DIR)/campus-10s --scan 60 \
	  --norm $(DEMO_DIR)/os0_norm.yaml --out $(DEMO_DIR)/lidar-net
	@echo "demo: pictures of frame 60 in $(DEMO_DIR)/pictures/, the fused scan 60 and images in $(DEMO_DIR)/fusion/, IoU tables, charts and the semantic map in $(DEMO_DIR)/eval/, scan 60 through the source-trained LiDAR network in $(DEMO_DIR)/lidar-net/, the sequence in $(DEMO_DIR)/campus-10s/"

bench: build
	$(BUILD)/bench/bench_core --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_sim --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_fusion --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_mapping --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
	$(BUILD)/bench/bench_lidar --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

install: build
	cmake --install $(BUILD) --prefix $(PREFIX)

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)
