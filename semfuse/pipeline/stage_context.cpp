#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

namespace {

std::optional<std::size_t> firstThermal(const io::SequenceManifest& m) {
  for (std::size_t c = 0; c < m.cameras.size(); ++c) {
    if (m.cameras[c].kind == io::CameraKind::kThermal) return c;
  }
  return std::nullopt;
}

}  // namespace

StageContext::StageContext(const PipelineConfig& cfg, const ScanFusion& f)
    : config(cfg),
      fusion(f),
      sequence(f.sequence()),
      manifest(f.sequence().manifest()),
      fast(cfg.playback == Playback::kFast),
      policy(fast ? QueuePolicy::kBlock : QueuePolicy::kDropOldest),
      thermal(firstThermal(manifest)),
      buffers(manifest.cameras.size()) {
  control.onAbort([this] {
    for (auto& b : buffers) b.abort();
  });
}

}  // namespace semfuse::pipeline
