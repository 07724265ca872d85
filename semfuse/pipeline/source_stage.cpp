#include "semfuse/pipeline/source_stage.hpp"

#include <thread>

namespace semfuse::pipeline {

SourceStage::SourceStage(StageContext& ctx, std::size_t lidar, Stage<Job>& lidar_stage, std::vector<Stage<Job>*> cameras)
    : ctx_(ctx),
      lidar_(lidar),
      lidar_stage_(lidar_stage),
      cameras_(std::move(cameras)),
      camera_released_(cameras_.size(), 0),
      last_taken_(cameras_.size() + 1, -std::numeric_limits<double>::infinity()) {
  metrics_.queue = [this] { return QueueCounters{events_read_, 0, 0}; };
}

bool SourceStage::admit(const SensorEvent& ev) {
  const bool is_lidar = ev.kind == SensorEvent::Kind::kLidar;
  if ((is_lidar && ev.stream != lidar_) || (!is_lidar && ev.stream >= cameras_.size())) {
    ++unknown_stream_;  // another LiDAR, or a stream the manifest does not have
    return false;
  }
  if (!(ev.stamp_s >= last_stamp_)) {
    ++out_of_order_;
    core::logWarn("pipeline: event of " + (is_lidar ? ctx_.fusion.lidar().name : ctx_.manifest.cameras[ev.stream].name) + " frame " +
                  std::to_string(ev.index) + " is older than the one before it: skipped");
    return false;
  }
  last_stamp_ = ev.stamp_s;
  if (!data0_) data0_ = ev.stamp_s;
  data_end_ = ev.stamp_s;
  return true;
}

void SourceStage::play(SensorSource& source) {
  const double cpu0 = threadCpuSeconds();
  while (!ctx_.control.aborted()) {
    std::optional<SensorEvent> ev;
    Clock::time_point t_read = Clock::now();
    try {
      ev = source.next();
    } catch (...) {
      ctx_.control.fail(std::current_exception());
      break;
    }
    if (!ev) break;
    ++events_read_;
    if (!admit(*ev)) continue;
    if (!ctx_.fast) {
      std::this_thread::sleep_until(ctx_.wall0 + std::chrono::duration_cast<Clock::duration>(
                                                     std::chrono::duration<double>((ev->stamp_s - *data0_) / ctx_.config.speed)));
      t_read = Clock::now();  // the source's time is reading and pushing, not waiting for the stamp
    }
    const bool is_lidar = ev->kind == SensorEvent::Kind::kLidar;
    const std::size_t slot = is_lidar ? cameras_.size() : ev->stream;
    const double rate = is_lidar ? ctx_.config.lidar_rate_hz : ctx_.config.cameraRate(ctx_.manifest.cameras[ev->stream].name);
    Stage<Job>& target = is_lidar ? lidar_stage_ : *cameras_[ev->stream];
    // The configured processing rate, with a 10 % tolerance for stamp jitter.
    if (rate > 0 && ev->stamp_s - last_taken_[slot] < 0.9 / rate) {
      std::lock_guard<std::mutex> lock(target.metrics().mutex);
      ++target.metrics().rate_skipped;
      ++metrics_.rate_skipped;
      continue;
    }
    last_taken_[slot] = ev->stamp_s;
    if (target.input().push(Job{*ev, camera_released_, Clock::now()}) && !is_lidar) ++camera_released_[ev->stream];
    const Clock::time_point done = Clock::now();  // this thread only: no lock needed
    metrics_.ms.push_back(1e3 * seconds(done - t_read));
    if (!metrics_.first_done) metrics_.first_done = done;
    metrics_.last_done = done;
  }
  metrics_.cpu_s = threadCpuSeconds() - cpu0;
  if (out_of_order_) core::logWarn("pipeline: " + std::to_string(out_of_order_) + " out-of-order events skipped");
  if (unknown_stream_) core::logWarn("pipeline: " + std::to_string(unknown_stream_) + " events of other streams skipped");
}

}  // namespace semfuse::pipeline
