#include "semfuse/eval/point_scores.hpp"

#include "semfuse/eval/map_eval.hpp"

namespace semfuse::eval {

void PointScores::add(const std::vector<core::ClassId>& truth, const std::vector<core::ClassId>* map_truth,
                      const std::vector<core::ClassId>& predicted, const std::vector<bool>& in_camera) {
  const PointSelection fov{&in_camera};
  if (!truth.empty()) {
    has_point_truth = true;
    addPointWise(point_all, truth, predicted);
    addPointWise(point_fov, truth, predicted, fov);
  }
  if (map_truth) {
    has_map_truth = true;
    addPointWise(map_all, *map_truth, predicted);
    addPointWise(map_fov, *map_truth, predicted, fov);
  }
}

}  // namespace semfuse::eval
