#pragma once
/// Pseudo-labels for retraining the LiDAR network (paper Sec. 3.5): camera semantics,
/// aggregated in a semantic map, label each point of a scan where the map is confident
/// (>= 80 % in the paper); the rest stays unknown. A ground reset then clears labels that
/// bled onto the ground plane at object borders: points on the locally fitted ground plane
/// whose label is not a ground class (road, sidewalk, vegetation, terrain) become unknown.

#include <cstdint>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::labelprop {

struct PseudoLabelStats {
  std::size_t points = 0;
  std::size_t labelled = 0;        ///< confident voxel: the map's class
  std::size_t no_voxel = 0;        ///< the map never observed the point's voxel (or a non-finite point)
  std::size_t low_confidence = 0;  ///< below min_confidence: unknown
  PseudoLabelStats& operator+=(const PseudoLabelStats& o);
};

/// For every point of `cloud_W` (already in the map's frame W), the argmax of its voxel
/// where the voxel's probability of that class is >= min_confidence, core::kUnknownClass
/// elsewhere. `horizon`: which estimate of the map (label propagation aggregates a whole
/// flight: kInfinite for a map with n = 0 or fold mode).
std::vector<core::ClassId> pseudoLabelsFromMap(const mapping::SemanticMap& map, const core::PointCloud& cloud_W,
                                               double min_confidence, mapping::Horizon horizon = mapping::Horizon::kShort,
                                               PseudoLabelStats* stats = nullptr);

/// The single-scan variant (the ablation's "camera overlay"): each point's own distribution
/// (e.g. camera-only fusion of this scan alone), its argmax where confident, unknown
/// elsewhere and where `mask` (if given) is false.
std::vector<core::ClassId> pseudoLabelsFromCloud(const core::PointCloud& cloud, double min_confidence,
                                                 const std::vector<bool>* mask = nullptr, PseudoLabelStats* stats = nullptr);

struct GroundResetConfig {
  double cell_m = 8.0;         ///< the ground plane is fitted per square cell of this size (x, y in W)
  double inlier_m = 0.15;      ///< a point this close to its cell's plane lies on the ground
  double max_tilt_deg = 25.0;  ///< a ground plane's normal is at most this far from vertical
  /// Only points at most this far above the cell's lowest points seed the plane: from above,
  /// the ground is the lowest surface, and roofs or walls must not win the fit.
  double seed_band_m = 1.5;
  int iterations = 60;         ///< RANSAC hypotheses per cell
  std::size_t min_points = 30; ///< cells with fewer points are left alone
  std::uint64_t seed = 1;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

struct GroundResetStats {
  std::size_t cells = 0, cells_fitted = 0;
  std::size_t ground_points = 0;  ///< within inlier_m of their cell's plane
  std::size_t reset = 0;          ///< ground points with a non-ground label, now unknown
};

/// Ground reset: per cell, a RANSAC plane fit (three points from the seed band, the
/// hypothesis with most inliers among all cell points whose normal is within max_tilt_deg
/// of vertical); points within inlier_m of it whose label is known and not a ground class
/// (LabelSpace::isGround) become core::kUnknownClass. `cloud_W` in a frame whose z is up.
/// Deterministic for a given seed.
GroundResetStats groundReset(const core::PointCloud& cloud_W, std::vector<core::ClassId>& labels, const core::LabelSpace& space,
                             const GroundResetConfig& config);

}  // namespace semfuse::labelprop
