#pragma once
/// Mapping (paper Sec. 3.4): the fused points de-skewed into the world frame and integrated
/// into the bounded semantic map.

#include <functional>
#include <vector>

#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class MappingStage : public Stage<FusedJob> {
 public:
  /// `progress` (may be empty): after each scan, with the scans done and the data time.
  MappingStage(StageContext& ctx, mapping::SemanticMap& map, BoundedQueue<SinkItem>& out,
               std::function<void(std::size_t scans, double data_s)> progress);
  void start();
  /// Read after join(): each scan's latency, seconds, and the memory after it.
  const std::vector<double>& latencies() const { return latency_s_; }
  std::vector<MemorySample>& memory() { return memory_; }

 private:
  void process(FusedJob& in);
  mapping::SemanticMap& map_;
  BoundedQueue<SinkItem>& out_;
  std::function<void(std::size_t, double)> progress_;
  std::vector<double> latency_s_;
  std::vector<MemorySample> memory_;
};

}  // namespace semfuse::pipeline
