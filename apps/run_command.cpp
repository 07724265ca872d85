// `semfuse run` and `semfuse demo`: the online pipeline over a sequence, evaluated and
// reported (workflows/run_and_evaluate.hpp).
#include <iostream>
#include <sstream>

#include "commands.hpp"
#include "semfuse/workflows/lidar_stats.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/text.hpp"

namespace semfuse::apps {

namespace fs = std::filesystem;

workflows::RunSummary runPipeline(const RunOptions& o, const core::LabelSpace& space) {
  workflows::RunOptions w = o.run;
  if (!o.playback.empty()) {
    try {
      w.playback = pipeline::parsePlayback(o.playback);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--playback: ") + e.what());
    }
  }
  ConsoleFeedback feedback;
  workflows::RunSummary s = workflows::runAndEvaluate(w, space, feedback);
  feedback.finish();
  using workflows::fixed;
  const pipeline::PipelineReport& rep = s.timing;
  std::cout << "\n" << rep.table() << "\nLiDAR output " << fixed(rep.cloud_hz, 2) << " Hz, images " << fixed(rep.image_hz, 2)
            << " Hz per camera, CPU load " << fixed(100 * rep.cpu_load, 1) << " %, peak memory " << fixed(rep.peak_rss_mb, 0) << " MiB\n";
  for (const auto& r : s.evaluation.allRows()) std::cout << r.kind << " mIoU, " << r.name << ": " << fixed(100 * r.cm.meanIou(), 1) << " %\n";
  std::cout << s.written.size() << " files in " << w.out << "\nreport: " << (fs::path(w.out) / "report" / "index.html").string() << "\n";
  return s;
}

namespace {

void addOutputOptions(CLI::App* cmd, RunOptions& o) {
  cmd->add_option("--config", o.run.config, "pipeline config YAML (docs/pipeline.md; default: the built-in defaults)");
  cmd->add_option("--playback", o.playback, "realtime or fast (overrides the config)");
  cmd->add_option("--speed", o.run.speed, "real-time playback speed (overrides the config)");
  cmd->add_option("--duration", o.run.duration_s, "seconds of the sequence to run (0: all; overrides the config)");
  cmd->add_option("--clouds-every", o.run.clouds_every, "write every n-th fused scan as PLY (0: none)")->capture_default_str();
  cmd->add_option("--images-every", o.run.images_every, "write every n-th fused image (0: none)")->capture_default_str();
  cmd->add_flag("--image-probs", o.run.image_probs, "also write the fused images' probabilities (.npz, 24 MB each at 848x480)");
}

}  // namespace

void addRunCommands(CLI::App& app, const GlobalOptions& global) {
  {
    auto* cmd = app.add_subcommand("run", "Run the online pipeline over a sequence: fused clouds and images, the map, timing (Table 2), evaluation, report");
    auto o = std::make_shared<RunOptions>();
    cmd->add_option("--sequence", o->run.sequence, "sequence folder")->required();
    cmd->add_option("--out", o->run.out, "output folder")->required();
    addOutputOptions(cmd, *o);
    addLidarModelOptions(cmd, o->run.lidar);
    cmd->callback([o, &global] { runPipeline(*o, loadLabelSpace(global)); });
  }
  {
    auto* cmd = app.add_subcommand("demo", "Simulate the default campus flight (cached), run the whole pipeline on it and write report/index.html");
    auto o = std::make_shared<RunOptions>();
    auto sim_duration = std::make_shared<double>(10.0);
    o->run.out = "demo-out";
    o->run.lidar.model = kAdaptedModel;
    cmd->add_option("--out", o->run.out, "output folder (the simulation is cached in it)")->capture_default_str();
    cmd->add_option("--flight-duration", *sim_duration, "seconds of flight to simulate")->capture_default_str();
    addOutputOptions(cmd, *o);
    cmd->add_option("--lidar-model", o->run.lidar.model, "LiDAR network; the simulator's LiDAR model when the file is absent")
        ->capture_default_str();
    cmd->callback([o, sim_duration, &global] {
      const core::LabelSpace space = loadLabelSpace(global);
      const fs::path out(o->run.out);
      std::ostringstream name;
      name << "campus-" << *sim_duration << "s";
      const fs::path seq_dir = out / name.str();
      if (!fs::exists(seq_dir / "sequence.yaml")) {
        SimulateOptions sim;
        sim.world = "campus";
        sim.seed = 1;
        sim.duration_s = *sim_duration;
        sim.out = seq_dir.string();
        runSimulate(sim, global);
      } else {
        std::cout << "using the cached simulation in " << seq_dir.string() << "\n";
      }
      workflows::RunOptions run = o->run;
      run.sequence = seq_dir.string();
      run.out = (out / "run").string();
      run.title = "semfuse demo";
      const io::Sequence seq = io::Sequence::open(seq_dir);
      const std::size_t frame = seq.manifest().lidars.at(0).stamps_s.size() / 2;
      fs::create_directories(fs::path(run.out) / "report" / "img" / "inputs");
      run.inputs = writePreview(seq, frame, fs::path(run.out) / "report" / "img" / "inputs", space);
      if (!fs::exists(run.lidar.model)) {
        std::cout << "no LiDAR network at " << run.lidar.model << ": the simulator's LiDAR model stands in\n";
        run.lidar.model.clear();
      } else if (run.lidar.model == kAdaptedModel) {
        run.note = "The LiDAR network was adapted to the OS0-128 by label propagation (docs/labelprop.md): "
                   "pseudo-labels from the camera-only maps of two other flights, virtual scans of a tilted car drive, "
                   "and the source drives; this flight was not among them. `semfuse demo --lidar-model " +
                   std::string(kSourceModel) + "` shows the source model and its domain gap instead.";
      } else if (run.lidar.model == kSourceModel) {
        run.note = "The LiDAR network is the source model, trained on simulated car drives with an HDL-64E-like "
                   "sensor: on the UAV's OS0-128 it suffers the domain gap of the paper's Sec. 3.5 (docs/lidar.md), "
                   "which is why LiDAR-only IoU is low and the fused cloud is good only inside the cameras' view. "
                   "Label propagation adapts it: the demo's default network (docs/labelprop.md).";
      }
      // A network trained for another sensor gets the OS0-128's own input statistics (no
      // labels needed: the adapted normalisation of Sec. 3.2); the adapted network was
      // trained with this sensor's projection and statistics already.
      if (!run.lidar.model.empty() && run.lidar.model != kAdaptedModel && run.lidar.norm.empty()) {
        run.lidar.norm = (out / "os0_norm.yaml").string();
        if (!fs::exists(run.lidar.norm)) workflows::lidarStatsYaml(seq_dir.string(), 5, 2, run.lidar.norm);
      }
      runPipeline({run, o->playback}, space);
    });
  }
}

}  // namespace semfuse::apps
