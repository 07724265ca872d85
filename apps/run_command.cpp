// `semfuse run` and `semfuse demo`: the online pipeline over a sequence, evaluated and
// reported (workflows/run_and_evaluate.hpp).
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/demo.hpp"
#include "semfuse/workflows/soak.hpp"
#include "semfuse/workflows/text.hpp"

namespace semfuse::apps {

namespace {

namespace fs = std::filesystem;

/// `semfuse run`'s settings (also the demo's output options).
struct RunOptions {
  workflows::RunOptions run;
  std::string playback;  ///< "" (the config's), realtime or fast
};

std::optional<pipeline::Playback> parsePlaybackOption(const std::string& name) {
  if (name.empty()) return std::nullopt;
  try {
    return pipeline::parsePlayback(name);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--playback: ") + e.what());
  }
}

void printSummary(const workflows::RunSummary& s) {
  using workflows::fixed;
  const pipeline::PipelineReport& rep = s.timing;
  std::cout << "\n" << rep.table() << "\nLiDAR output " << fixed(rep.cloud_hz, 2) << " Hz, images " << fixed(rep.image_hz, 2)
            << " Hz per camera, CPU load " << fixed(100 * rep.cpu_load, 1) << " %, peak memory " << fixed(rep.peak_rss_mb, 0) << " MiB\n";
  for (const auto& r : s.evaluation.allRows()) std::cout << r.kind << " mIoU, " << r.name << ": " << fixed(100 * r.cm.meanIou(), 1) << " %\n";
  const fs::path report = s.written.back();  // report/index.html comes last
  std::cout << s.written.size() << " files in " << report.parent_path().parent_path().string() << "\nreport: " << report.string() << "\n";
}

void addOutputOptions(CLI::App* cmd, RunOptions& o) {
  cmd->add_option("--config", o.run.config, "pipeline config YAML (docs/pipeline.md; default: the built-in defaults)");
  cmd->add_option("--playback", o.playback, "realtime or fast (overrides the config)");
  cmd->add_option("--speed", o.run.speed, "real-time playback speed (overrides the config)");
  cmd->add_option("--duration", o.run.duration_s, "seconds of the sequence to run (0: all; overrides the config)");
  cmd->add_option("--clouds-every", o.run.clouds_every, "write every n-th fused scan as PLY (0: none)")->capture_default_str();
  cmd->add_option("--images-every", o.run.images_every, "write every n-th fused image (0: none)")->capture_default_str();
  cmd->add_flag("--image-probs", o.run.image_probs, "also write the fused images' probabilities (.npz, 24 MB each at 848x480)");
  cmd->add_option("--record", o.run.record, "record the outputs as ROS 2 messages into this MCAP bag (docs/robot.md)");
  cmd->add_flag("--record-log-probs", o.run.record_log_probs, "the recorded clouds also carry every class's log-probability");
}

}  // namespace

void addRunCommands(CLI::App& app, const GlobalOptions& global) {
  {
    auto* cmd = app.add_subcommand("run", "Run the online pipeline over a sequence: fused clouds and images, the map, timing (Table 2), evaluation, report");
    auto o = std::make_shared<RunOptions>();
    auto* seq = cmd->add_option("--sequence", o->run.sequence, "sequence folder");
    auto* bag = cmd->add_option("--bag", o->run.bag, "a ROS 2 bag (MCAP) instead of a sequence folder (docs/robot.md)");
    seq->excludes(bag);
    cmd->add_option("--topics", o->run.topics, "the bag's topic mapping YAML (default: <bag stem>.topics.yaml beside it)")->needs(bag);
    cmd->add_option("--out", o->run.out, "output folder")->required();
    addOutputOptions(cmd, *o);
    addLidarModelOptions(cmd, o->run.lidar);
    cmd->callback([o, &global] {
      if (o->run.sequence.empty() && o->run.bag.empty()) throw CLI::ValidationError("--sequence or --bag", "one of them is needed");
      workflows::RunOptions run = o->run;
      run.playback = parsePlaybackOption(o->playback);
      ConsoleFeedback feedback;
      const workflows::RunSummary s = workflows::runAndEvaluate(run, loadLabelSpace(global), feedback);
      feedback.finish();
      printSummary(s);
    });
  }
  {
    auto* cmd = app.add_subcommand("demo", "Simulate the default campus flight (cached), run the whole pipeline on it and write report/index.html");
    struct DemoCli {
      workflows::DemoOptions demo;
      RunOptions output;  ///< the output options, copied into demo.run
    };
    auto o = std::make_shared<DemoCli>();
    o->output.run = o->demo.run;
    cmd->add_option("--out", o->output.run.out, "output folder (the simulation is cached in it)")->capture_default_str();
    cmd->add_option("--flight-duration", o->demo.flight_duration_s, "seconds of flight to simulate")->capture_default_str();
    addOutputOptions(cmd, o->output);
    cmd->add_flag("--bag", o->demo.from_bag, "run from the flight's MCAP bag (exported once, cached) instead of its sequence folder");
    cmd->add_option("--lidar-model", o->output.run.lidar.model, "LiDAR network; the simulator's LiDAR model when the file is absent")
        ->capture_default_str();
    cmd->callback([o, &global] {
      o->demo.run = o->output.run;
      o->demo.run.playback = parsePlaybackOption(o->output.playback);
      ConsoleFeedback feedback;
      const workflows::RunSummary s = workflows::runDemo(o->demo, loadLabelSpace(global), feedback);
      feedback.finish();
      printSummary(s);
    });
  }
  {
    auto* cmd = app.add_subcommand("soak", "A long live-simulated flight through the whole pipeline in real time, with faults injected: "
                                           "memory, map size, drops and latency every minute (docs/testing.md)");
    auto o = std::make_shared<workflows::SoakOptions>();
    cmd->add_option("--duration", o->duration_s, "seconds of flight")->capture_default_str();
    cmd->add_option("--out", o->out, "output folder")->capture_default_str();
    cmd->add_option("--config", o->config, "pipeline config YAML (default: the built-in defaults)");
    cmd->add_option("--lidar-model", o->lidar.model, "LiDAR network (\"\": the simulator's LiDAR model)")->capture_default_str();
    cmd->add_option("--seed", o->seed, "world, flight and noise seed")->capture_default_str();
    cmd->add_option("--sample-every", o->sample_every_s, "seconds of flight per row of soak.csv")->capture_default_str();
    cmd->add_flag("!--no-faults", o->faults, "inject no faults");
    cmd->callback([o, &global] {
      using workflows::fixed;
      ConsoleFeedback feedback;
      const workflows::SoakSummary s = workflows::runSoak(*o, loadLabelSpace(global), feedback);
      feedback.finish();
      const pipeline::PipelineReport& rep = s.timing;
      std::cout << "\n" << rep.table() << "\nLiDAR output " << fixed(rep.cloud_hz, 2) << " Hz, images " << fixed(rep.image_hz, 2)
                << " Hz per camera, CPU load " << fixed(100 * rep.cpu_load, 1) << " %, peak memory " << fixed(rep.peak_rss_mb, 0) << " MiB\n"
                << "memory from " << fixed(s.plateau_from_s / 60, 1) << " min: " << fixed(s.rss_plateau_min_mb, 0) << " to "
                << fixed(s.rss_plateau_max_mb, 0) << " MiB (" << fixed(100 * s.rssSpread(), 1) << " %); map " << s.map_voxels
                << " voxels; scan latency p50 " << fixed(s.latency_p50_ms, 1) << " ms, p95 " << fixed(s.latency_p95_ms, 1) << " ms, p99 "
                << fixed(s.latency_p99_ms, 1) << " ms, max " << fixed(s.latency_max_ms, 1) << " ms\n";
      for (const auto& f : s.faults) {
        std::cout << "fault " << f.kind << " at " << fixed(f.at_s, 1) << " s: injected " << f.injected << ", expected " << f.expected
                  << ", counted " << f.counted << (f.accounted() ? "" : "  MISMATCH") << "\n";
      }
      for (const auto& b : s.balance) {
        if (b.unaccounted) std::cout << "stage " << b.stage << ": " << b.unaccounted << " inputs unaccounted for\n";
      }
      std::cout << "soak record: " << (fs::path(o->out) / "soak.md").string() << "\n";
      if (!s.ok()) throw std::runtime_error("soak: a fault or an input went uncounted (see above)");
    });
  }
}

}  // namespace semfuse::apps
