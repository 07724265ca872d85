#include "semfuse/pipeline/lidar_stage.hpp"

#include "semfuse/core/error.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"

namespace semfuse::pipeline {

LidarStage::LidarStage(StageContext& ctx, bool network, BoundedQueue<ScanJob>& out)
    : Stage(ctx, std::string("LiDAR ") + (network ? "network " : "sim model ") + ctx.fusion.lidar().name), network_(network), out_(out) {}

void LidarStage::start() {
  std::promise<void> ready;
  std::future<void> done = ready.get_future();
  runner_.start([this](const Job& job) { out_.push(ScanJob{job, ctx_.fusion.loadCloud(job.event.index)}); },
                [this, &ready] {
                  struct Ready {  // set however warmUp ends
                    std::promise<void>& p;
                    ~Ready() { p.set_value(); }
                  } r{ready};
                  warmUp();
                });
  done.wait();
}

// The network runs once on the stage's thread before the playback starts: LibTorch's thread
// count is per calling thread (OpenMP), and the first pass allocates and spins up its
// thread team (several times a normal pass), which would otherwise cost the first scans.
void LidarStage::warmUp() const {
  if (!network_) return;
  perception::configureTorchRuntime(ctx_.config.torch_threads);
  try {
    if (ctx_.fusion.numScans() > 0) ctx_.fusion.loadCloud(0);
  } catch (const core::FileError& e) {
    core::logWarn(std::string("pipeline: the network's warm-up pass failed: ") + e.what());
  }
}

}  // namespace semfuse::pipeline
