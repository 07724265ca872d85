#pragma once
/// Export of a semantic map for people and tools: PLY of the voxel means (CloudCompare,
/// Open3D, MeshLab) and a SemanticKITTI-style labelled cloud.

#include <filesystem>

#include "semfuse/core/label_space.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::mapping {

struct MapExportOptions {
  Horizon horizon = Horizon::kShort;
  bool probabilities = false;  ///< prob_0..prob_{C-1} columns
};

/// PLY, binary little endian, one vertex per voxel at its mean: x y z, label (argmax),
/// red green blue (class colour), confidence (argmax probability), entropy (nats), count
/// (points integrated), and the probabilities on request. Written atomically.
void writeMapPly(const std::filesystem::path& path, const SemanticMap& map, const core::LabelSpace& space,
                 const MapExportOptions& options = {});

/// SemanticKITTI layout: `bin` float32 x y z and confidence as the intensity; `label`
/// uint32 with semantic = class id + 1 (0 = unlabelled), as io/kitti_export.hpp writes.
void writeMapKitti(const std::filesystem::path& bin, const std::filesystem::path& label, const SemanticMap& map,
                   Horizon horizon = Horizon::kShort);

}  // namespace semfuse::mapping
