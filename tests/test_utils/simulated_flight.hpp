#pragma once
/// A test suite's simulated flight, made once for the suite (header-only: only the suites
/// that link semfuse::sim include it). A suite derives with itself as the tag and simulates
/// in its SetUpTestSuite:
///
///   class Flight : public test::SimulatedFlight<Flight> {
///    protected:
///     static void SetUpTestSuite() { simulate(config with its duration, rig, ...); }
///   };

#include <gtest/gtest.h>

#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/error_models.hpp"
#include "semfuse/sim/simulation.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::test {

template <typename Tag>
class SimulatedFlight : public ::testing::Test {
 protected:
  /// The campus world of seed 1 (or $SEMFUSE_TEST_SEED: scripts/seed-sweep.sh runs the
  /// flight suites over several worlds, flights and noise draws, to set their floors) with
  /// the given duration, rig and ground-truth map.
  static sim::SimulationConfig campus(double duration_s, bool ground_truth_map) {
    sim::SimulationConfig cfg;
    const std::uint64_t seed = testSeed();
    cfg.world = sim::presetWorldConfig("campus", seed);
    cfg.flight.seed = cfg.noise_seed = seed;
    cfg.duration_s = duration_s;
    cfg.ground_truth_map = ground_truth_map;
    return cfg;
  }
  /// Simulates into DIR/flight and opens the sequence.
  static void simulate(const sim::SimulationConfig& cfg) {
    dir_ = new TempDir;
    space_ = new core::LabelSpace(core::LabelSpace::semfuse15());
    sim::runSimulation(cfg, *space_, dir_->path() / "flight");
    sequence_ = new io::Sequence(io::Sequence::open(dir_->path() / "flight"));
    perception_ = new sim::SimulatedPerception(sim::SimulatedPerceptionConfig(), *space_);
  }
  static void TearDownTestSuite() {
    delete perception_;
    delete sequence_;
    delete space_;
    delete dir_;
    perception_ = nullptr, sequence_ = nullptr, space_ = nullptr, dir_ = nullptr;
  }
  static std::filesystem::path flightDir() { return dir_->path() / "flight"; }
  static inline TempDir* dir_ = nullptr;
  static inline core::LabelSpace* space_ = nullptr;
  static inline io::Sequence* sequence_ = nullptr;
  /// The simulator's error models: the perception of the "sim" backends.
  static inline sim::SimulatedPerception* perception_ = nullptr;
};

}  // namespace semfuse::test
