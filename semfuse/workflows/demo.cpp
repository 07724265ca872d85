#include "semfuse/workflows/demo.hpp"

#include <sstream>

#include "semfuse/io/sequence.hpp"
#include "semfuse/workflows/bag_io.hpp"
#include "semfuse/workflows/lidar_stats.hpp"
#include "semfuse/workflows/pictures.hpp"
#include "semfuse/workflows/simulate.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

namespace {

/// The report's note on the LiDAR network the demo runs.
std::string noteOn(const std::string& model) {
  if (model == kAdaptedModel) {
    return "The LiDAR network was adapted to the OS0-128 by label propagation (docs/labelprop.md): "
           "pseudo-labels from the camera-only maps of two other flights, virtual scans of a tilted car drive, "
           "and the source drives; this flight was not among them. `semfuse demo --lidar-model " +
           std::string(kSourceModel) + "` shows the source model and its domain gap instead.";
  }
  if (model == kSourceModel) {
    return "The LiDAR network is the source model, trained on simulated car drives with an HDL-64E-like "
           "sensor: on the UAV's OS0-128 it suffers the domain gap of the paper's Sec. 3.5 (docs/lidar.md), "
           "which is why LiDAR-only IoU is low and the fused cloud is good only inside the cameras' view. "
           "Label propagation adapts it: the demo's default network (docs/labelprop.md).";
  }
  return "";
}

}  // namespace

RunSummary runDemo(const DemoOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const fs::path out(o.run.out);
  std::ostringstream name;
  name << "campus-" << o.flight_duration_s << "s";
  const fs::path seq_dir = out / name.str();
  if (!fs::exists(seq_dir / "sequence.yaml")) {
    SimulateOptions sim;
    sim.world = "campus";
    sim.seed = 1;
    sim.duration_s = o.flight_duration_s;
    sim.out = seq_dir.string();
    simulate(sim, space, feedback);
  } else {
    feedback.line("using the cached simulation in " + seq_dir.string());
  }
  RunOptions run = o.run;
  run.sequence = seq_dir.string();
  run.out = (out / "run").string();
  const io::Sequence seq = io::Sequence::open(seq_dir);
  const std::size_t frame = seq.manifest().lidars.at(0).stamps_s.size() / 2;
  fs::create_directories(fs::path(run.out) / "report" / "img" / "inputs");
  run.inputs = writePreview(seq, frame, fs::path(run.out) / "report" / "img" / "inputs", space);
  if (!fs::exists(run.lidar.model)) {
    feedback.line("no LiDAR network at " + run.lidar.model + ": the simulator's LiDAR model stands in");
    run.lidar.model.clear();
  }
  run.note = noteOn(run.lidar.model);
  if (o.from_bag) {
    ExportBagOptions e;
    e.sequence = seq_dir.string();
    e.out = (out / (name.str() + ".mcap")).string();
    if (!fs::exists(e.out)) {
      exportBag(e, feedback);
    } else {
      feedback.line("using the cached bag " + e.out);
    }
    run.bag = e.out;
  }
  // A network trained for another sensor gets the OS0-128's own input statistics (no
  // labels needed: the adapted normalisation of Sec. 3.2); the adapted network was
  // trained with this sensor's projection and statistics already.
  if (!run.lidar.model.empty() && run.lidar.model != kAdaptedModel && run.lidar.norm.empty()) {
    run.lidar.norm = (out / "os0_norm.yaml").string();
    if (!fs::exists(run.lidar.norm)) lidarStatsYaml(seq_dir.string(), 5, 2, run.lidar.norm, feedback);
  }
  return runAndEvaluate(run, space, feedback);
}

}  // namespace semfuse::workflows
