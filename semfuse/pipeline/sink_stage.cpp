#include "semfuse/pipeline/sink_stage.hpp"

namespace semfuse::pipeline {

namespace {
constexpr std::size_t kSinkQueue = 16;
}  // namespace

SinkStage::SinkStage(StageContext& ctx, const PipelineSinks& sinks)
    : Stage(ctx, "output (writing and evaluation)", kSinkQueue, QueuePolicy::kBlock), sinks_(sinks) {}

void SinkStage::start() {
  runner_.start([this](const SinkItem& item) {
    if (const auto* r = std::get_if<ScanResult>(&item)) {
      if (sinks_.scan) sinks_.scan(*r);
    } else if (sinks_.image) {
      sinks_.image(std::get<ImageResult>(item));
    }
  });
}

}  // namespace semfuse::pipeline
