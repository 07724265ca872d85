#pragma once
/// A camera's perceived frames, held for the stages that synchronise with them.

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "semfuse/pipeline/frame_sync.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"

namespace semfuse::pipeline {

/// The perceived frames of one camera, for synchronisation. A frame is kept while a
/// consumer may still choose it: every consumer (cloud fusion; the image fusions for the
/// thermal camera) asks with non-decreasing stamps, so once each has asked at or after the
/// next frame's stamp, a frame is never the latest one not newer than the stamp again.
/// That makes kFast playback reproducible however far the cameras run ahead; `cap` bounds
/// the frames kept in any case (a stalled consumer in kRealTime playback).
class FrameBuffer {
 public:
  void configure(std::size_t consumers, std::size_t cap) {
    cursors_.assign(consumers, -std::numeric_limits<double>::infinity());
    cap_ = cap;
  }
  void add(std::shared_ptr<const CameraFrame> frame) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (frame) {
        frames_.push_back(std::move(frame));
        std::sort(frames_.begin(), frames_.end(), [](const auto& a, const auto& b) { return a->stamp_s < b->stamp_s; });
        evict();
      }
      ++processed_;
    }
    changed_.notify_all();
  }
  void abort() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      aborted_ = true;
    }
    changed_.notify_all();
  }
  /// The latest frame not newer than t within max_age, for `consumer`; with `wait_for`,
  /// first waits until that many of the camera's events have been perceived (or failed).
  std::shared_ptr<const CameraFrame> latest(std::size_t consumer, double t, double max_age, std::optional<std::size_t> wait_for,
                                            FrameSyncStats& stats) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (wait_for) changed_.wait(lock, [&] { return aborted_ || processed_ >= *wait_for; });
    std::vector<double> stamps;
    for (const auto& f : frames_) stamps.push_back(f->stamp_s);
    const auto k = latestFrameWithin(stamps, t, max_age, &stats);
    std::shared_ptr<const CameraFrame> found = k ? frames_[*k] : nullptr;
    cursors_.at(consumer) = std::max(cursors_[consumer], t);
    evict();
    return found;
  }

 private:
  void evict() {
    const double done = cursors_.empty() ? std::numeric_limits<double>::infinity() : *std::min_element(cursors_.begin(), cursors_.end());
    while (frames_.size() > 1 && (frames_[1]->stamp_s <= done || frames_.size() > cap_)) frames_.pop_front();
  }

  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::shared_ptr<const CameraFrame>> frames_;
  std::vector<double> cursors_;
  std::size_t cap_ = 4;
  std::size_t processed_ = 0;
  bool aborted_ = false;
};

}  // namespace semfuse::pipeline
