#pragma once
/// Sequences and pipeline outputs as ROS 2 bags (MCAP): `semfuse export-bag` writes a
/// sequence with its ground truth and a topic mapping for `semfuse run --bag`; the recorder
/// writes the online pipeline's outputs (`semfuse run --record`). Topics: docs/robot.md.

#include <filesystem>
#include <memory>
#include <string>

#include "semfuse/core/label_space.hpp"
#include "semfuse/io/bag_sequence.hpp"
#include "semfuse/io/mcap.hpp"
#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/pipeline/outputs.hpp"
#include "semfuse/workflows/feedback.hpp"

namespace semfuse::workflows {

struct ExportBagOptions {
  std::string sequence, out;  ///< out: the .mcap; its mapping goes beside it as <stem>.topics.yaml
  io::mcap::Compression compression = io::mcap::Compression::kZstd;
  double duration_s = 0;      ///< seconds from the start (0: all)
  bool ground_truth = true;   ///< also label images, boxes and the voxel map
};

struct ExportBagSummary {
  std::filesystem::path bag, topics;
  std::uint64_t messages = 0;
  std::uintmax_t bytes = 0;
};

/// The topic mapping export-bag writes for a sequence (frames: map, base_link, one per
/// sensor named after it).
io::BagTopics exportedTopics(const io::SequenceManifest& manifest, bool ground_truth);

ExportBagSummary exportBag(const ExportBagOptions& options, const Feedback& feedback = {});

/// The pipeline's outputs as ROS 2 messages (thread-safe; called from the sink thread):
///   /semfuse/cloud            PointCloud2 in map: x, y, z, label (uint16), confidence (float32)
///                             [, logp_<class> (float32) per class]
///   /semfuse/<cam>/labels     Image mono8, the fused image's classes
///   /semfuse/<cam>/labels_color Image rgb8, coloured by the label space
///   /semfuse/<cam>/detections vision_msgs Detection2DArray
///   /semfuse/map              PointCloud2 of voxel centres: label, confidence, prob_<class>
///   /tf                       map -> base_link at each scan; /tf_static base_link -> sensors
class BagRecorder {
 public:
  /// lz4 chunks by default: on the demo flight recording costs 3.6 % more process CPU with
  /// lz4 and 5.2 % with zstd, for files of 98 and 75 MB (docs/robot.md).
  BagRecorder(const std::filesystem::path& path, const io::Sequence& sequence, const core::LabelSpace& space, bool log_probs,
              io::mcap::Compression compression = io::mcap::Compression::kLz4);
  ~BagRecorder();
  void scan(const pipeline::ScanResult& r);
  void image(const pipeline::ImageResult& r);
  /// The map once, at the end, then closes the file.
  void finish(const mapping::SemanticMap& map, double stamp_s);
  std::uint64_t messages() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace semfuse::workflows
