#pragma once
/// Evaluation against ground truth (paper Sec. 4.2), each with the IoU it yields named:
///  - point-wise: each segmented point's argmax against its ground-truth point label;
///  - point-vs-map: each point's argmax against the ground-truth voxel map (the paper's
///    measure: an annotated aggregated map, 0.25 m), summed over a sequence;
///  - voxel-wise (map-vs-map): each ground-truth voxel against the map's voxel there.
/// The camera-FoV variant counts only points inside a camera frustum; unlabelled points
/// (no ground truth, or no prediction in camera-only mode) are not counted at all.
/// Reports of the results: eval/report.hpp.

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <tsl/robin_map.h>
#include <vector>

#include "semfuse/core/hash.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::eval {

/// A static ground-truth voxel map: cell -> class.
class GroundTruthMap {
 public:
  GroundTruthMap(double voxel_size_m, const std::vector<Eigen::Vector3i>& cells, const std::vector<core::ClassId>& labels);
  double voxelSize() const { return voxel_size_m_; }
  std::size_t size() const { return cells_.size(); }
  /// The class of the voxel containing p_W, kUnknownClass where the map has none.
  core::ClassId at(const Eigen::Vector3d& p_W) const;
  /// at() for every point of the cloud moved by T_W_S (non-finite points: kUnknownClass).
  std::vector<core::ClassId> labelsAt(const core::PointCloud& cloud, const geometry::SE3& T_W_S) const;
  const std::vector<Eigen::Vector3i>& cells() const { return cells_; }
  const std::vector<core::ClassId>& labels() const { return labels_; }

 private:
  double voxel_size_m_;
  std::vector<Eigen::Vector3i> cells_;
  std::vector<core::ClassId> labels_;
  tsl::robin_map<std::uint64_t, core::ClassId, core::MixHash> index_;
};

/// The sequence's static ground-truth voxel map (gt/voxels.npz), std::nullopt when the
/// simulation wrote none; a malformed file is a core::FileError.
std::optional<GroundTruthMap> loadGroundTruthMap(const io::Sequence& sequence);

/// Which points count: all, or only those seen by a camera (`mask`, one flag per point).
struct PointSelection {
  const std::vector<bool>* mask = nullptr;
  bool counts(std::size_t i) const { return !mask || (*mask)[i]; }
};

/// Point-wise: `cloud.labels` (ground truth) against `predicted` (argmax per point).
void addPointWise(ConfusionMatrix& cm, const core::PointCloud& cloud, const std::vector<core::ClassId>& predicted,
                  PointSelection selection = {});
/// Point-wise against any per-point truth (e.g. GroundTruthMap::labelsAt, computed once for
/// several predictions).
void addPointWise(ConfusionMatrix& cm, const std::vector<core::ClassId>& truth, const std::vector<core::ClassId>& predicted,
                  PointSelection selection = {});
/// Point-vs-map: the points, moved by T_W_S, against the ground-truth voxel map.
void addPointVsMap(ConfusionMatrix& cm, const GroundTruthMap& gt, const core::PointCloud& cloud, const geometry::SE3& T_W_S,
                   const std::vector<core::ClassId>& predicted, PointSelection selection = {});
/// Voxel-wise: every ground-truth voxel the map has observed against the map's label at its
/// centre. Accuracy and coverage are kept apart: ground-truth voxels the map never saw are
/// counted in `coverage`, not as misses; map voxels without ground truth are not counted.
struct MapVsMap {
  ConfusionMatrix cm;
  std::size_t gt_voxels = 0, observed = 0;
  /// Per ground-truth voxel (GroundTruthMap::cells order): the map's label, kUnknownClass
  /// where unobserved; for other counts (e.g. over the voxels another map observed, with the
  /// unobserved ones as misses: the paper's Table 6 for a camera-only map's full FoV).
  std::vector<core::ClassId> predicted;
  double coverage() const { return gt_voxels ? static_cast<double>(observed) / gt_voxels : 0.0; }
};
MapVsMap mapVsMap(const mapping::SemanticMap& map, const GroundTruthMap& gt, mapping::Horizon horizon = mapping::Horizon::kShort);

}  // namespace semfuse::eval
