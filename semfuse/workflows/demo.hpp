#pragma once
/// The demo (`semfuse demo`, `make demo`): the default 10 s campus flight simulated (cached in
/// OUT), the whole online pipeline run on it with the committed LiDAR network, evaluated
/// against the ground truth, and reported in OUT/run/report/index.html.

#include <string>

#include "semfuse/workflows/run_and_evaluate.hpp"

namespace semfuse::workflows {

/// The committed LiDAR networks, relative to the repository: trained on the source domain
/// (docs/lidar.md), and adapted to the OS0-128 by label propagation (docs/labelprop.md).
constexpr const char* kSourceModel = "models/lidar/source_hdl64/best.pt";
constexpr const char* kAdaptedModel = "models/lidar/labelprop_os0/last.ts";

struct DemoOptions {
  double flight_duration_s = 10.0;
  bool from_bag = false;  ///< run from the flight exported as an MCAP bag (cached beside it)
  /// The run's settings: out is the demo's folder (the simulation is cached in it, the run
  /// goes to OUT/run); a LiDAR model that is absent leaves the simulator's LiDAR model.
  RunOptions run;
  DemoOptions() {
    run.out = "demo-out";
    run.lidar.model = kAdaptedModel;
    run.title = "semfuse demo";
  }
};

RunSummary runDemo(const DemoOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

}  // namespace semfuse::workflows
