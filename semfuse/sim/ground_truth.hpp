#pragma once
/// Ground truth beyond the per-ray labels: the voxel map of the static world (paper
/// Sec. 4.2 evaluates against a 0.25 m ground-truth voxel map) and dynamic object tracks.

#include <Eigen/Core>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/sim/world.hpp"

namespace semfuse::sim {

struct GroundTruthVoxels {
  double voxel_size_m = 0.25;
  std::vector<Eigen::Vector3i> index;  ///< voxel (i, j, k): centre at (index + 0.5) * size
  std::vector<core::ClassId> label;    ///< majority class of the surface inside the voxel
};

/// Voxelises every static surface by sampling its triangles at a third of the voxel size;
/// each voxel takes the class with the most surface samples. Sorted by index.
GroundTruthVoxels voxelizeStaticWorld(const World& world, double voxel_size_m,
                                      std::size_t num_classes);

/// One pose sample of a dynamic object.
struct TrackSample {
  double stamp_s;
  std::uint32_t instance_id;
  core::ClassId class_id;
  Eigen::Vector3d position_W;
  double yaw_rad;
};
/// Poses of every dynamic object at `rate_hz` over [0, duration].
std::vector<TrackSample> dynamicTracks(const World& world, double duration_s, double rate_hz);

}  // namespace semfuse::sim
