#pragma once
/// LiDAR perception (paper Sec. 3.2): the scan, its points, and their class distribution
/// from the LiDAR network or the simulator's LiDAR model.

#include <future>

#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class LidarStage : public Stage<Job> {
 public:
  /// `network`: whether the distribution comes from a network (warmed up before the run).
  LidarStage(StageContext& ctx, bool network, BoundedQueue<ScanJob>& out);
  /// Starts the thread and returns once the network's warm-up pass is done.
  void start();

 private:
  void warmUp() const;
  bool network_;
  BoundedQueue<ScanJob>& out_;
};

}  // namespace semfuse::pipeline
