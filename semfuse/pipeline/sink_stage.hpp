#pragma once
/// The output stage: the caller's sinks (writing and evaluation) on a thread of their own,
/// timed apart from the system's load. Outputs are never dropped: a slow sink holds the
/// pipeline back instead.

#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class SinkStage : public Stage<SinkItem> {
 public:
  SinkStage(StageContext& ctx, const PipelineSinks& sinks);
  void start();

 private:
  const PipelineSinks& sinks_;
};

}  // namespace semfuse::pipeline
