#pragma once
/// Cloud fusion (paper Sec. 3.3, Eq. 1-5): each scan with every camera's latest perceived
/// frame that is not newer than the end of the sweep and not older than the maximum age.

#include <map>
#include <string>

#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class CloudFusionStage : public Stage<ScanJob> {
 public:
  CloudFusionStage(StageContext& ctx, BoundedQueue<FusedJob>& out);
  void start();
  /// Per camera: frames found for the scans (read after join()).
  const std::map<std::string, FrameSyncStats>& sync() const { return sync_; }

 private:
  void process(ScanJob& in);
  BoundedQueue<FusedJob>& out_;
  std::map<std::string, FrameSyncStats> sync_;
  std::vector<FrameSyncStats*> sync_of_;  ///< per camera
};

}  // namespace semfuse::pipeline
