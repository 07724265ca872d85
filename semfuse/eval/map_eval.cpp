#include "semfuse/eval/map_eval.hpp"

#include <stdexcept>

namespace semfuse::eval {

GroundTruthMap::GroundTruthMap(double voxel_size_m, const std::vector<Eigen::Vector3i>& cells,
                               const std::vector<core::ClassId>& labels)
    : voxel_size_m_(voxel_size_m), cells_(cells), labels_(labels) {
  if (!(voxel_size_m > 0)) throw std::invalid_argument("GroundTruthMap: voxel size must be positive");
  if (cells.size() != labels.size()) throw std::invalid_argument("GroundTruthMap: one label per cell needed");
  index_.reserve(cells.size());
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (!core::packableCell(cells[i])) throw std::invalid_argument("GroundTruthMap: cell " + std::to_string(i) + " out of range");
    index_.emplace(core::packCell(cells[i]), labels[i]);
  }
}

core::ClassId GroundTruthMap::at(const Eigen::Vector3d& p) const {
  const Eigen::Vector3i c = (p / voxel_size_m_).array().floor().cast<int>();
  if (!core::packableCell(c)) return core::kUnknownClass;
  const auto it = index_.find(core::packCell(c));
  return it == index_.end() ? core::kUnknownClass : it->second;
}

std::vector<core::ClassId> GroundTruthMap::labelsAt(const core::PointCloud& cloud, const geometry::SE3& T_W_S) const {
  std::vector<core::ClassId> out(cloud.size(), core::kUnknownClass);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.positions[i].allFinite()) out[i] = at(T_W_S * cloud.positions[i].cast<double>());
  }
  return out;
}

void addPointWise(ConfusionMatrix& cm, const std::vector<core::ClassId>& truth, const std::vector<core::ClassId>& predicted,
                  PointSelection sel) {
  if (predicted.size() != truth.size()) {
    throw std::invalid_argument("evaluation: " + std::to_string(predicted.size()) + " predictions for " + std::to_string(truth.size()) + " points");
  }
  if (sel.mask && sel.mask->size() != truth.size()) throw std::invalid_argument("evaluation: the FoV mask does not match the cloud");
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (sel.counts(i)) cm.add(truth[i], predicted[i]);  // unknown ground truth (no label, no voxel) is not counted
  }
}

void addPointWise(ConfusionMatrix& cm, const core::PointCloud& cloud, const std::vector<core::ClassId>& predicted,
                  PointSelection sel) {
  if (cloud.labels.size() != cloud.size()) throw std::invalid_argument("point-wise evaluation: the cloud has no ground-truth labels");
  addPointWise(cm, cloud.labels, predicted, sel);
}

void addPointVsMap(ConfusionMatrix& cm, const GroundTruthMap& gt, const core::PointCloud& cloud, const geometry::SE3& T_W_S,
                   const std::vector<core::ClassId>& predicted, PointSelection sel) {
  addPointWise(cm, gt.labelsAt(cloud, T_W_S), predicted, sel);
}

std::optional<GroundTruthMap> loadGroundTruthMap(const io::Sequence& seq) {
  if (!seq.hasGroundTruthVoxels()) return std::nullopt;
  std::vector<Eigen::Vector3i> cells;
  std::vector<core::ClassId> labels;
  seq.readGroundTruthVoxels(cells, labels);
  return GroundTruthMap(seq.manifest().gt_voxel_size_m, cells, labels);
}

MapVsMap mapVsMap(const mapping::SemanticMap& map, const GroundTruthMap& gt, mapping::Horizon horizon) {
  MapVsMap r{ConfusionMatrix(map.numClasses()), gt.size(), 0, std::vector<core::ClassId>(gt.size(), core::kUnknownClass)};
  const double half = 0.5 * gt.voxelSize();
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const Eigen::Vector3d centre = gt.cells()[i].cast<double>() * gt.voxelSize() + Eigen::Vector3d::Constant(half);
    const auto v = map.at(centre, horizon);
    if (!v) continue;  // never observed: coverage, not accuracy
    ++r.observed;
    r.cm.add(gt.labels()[i], v->label);
    r.predicted[i] = v->label;
  }
  return r;
}

}  // namespace semfuse::eval
