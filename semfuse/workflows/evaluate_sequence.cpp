#include "semfuse/workflows/evaluate_sequence.hpp"

#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/mapping/map_export.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/workflows/lidar_network.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

namespace {

/// The modes in the order of the report's rows.
struct Mode {
  const char* name;
  const eval::PointScores* scores;
  bool all_points;  ///< camera-only has no evidence outside the FoV
};

std::vector<eval::IouResult> rows(const std::vector<Mode>& modes, const char* kind, bool map) {
  std::vector<eval::IouResult> out;
  for (const Mode& m : modes) {
    if (m.all_points) out.push_back({std::string(m.name) + ", all points", kind, map ? m.scores->map_all : m.scores->point_all});
    out.push_back({std::string(m.name) + ", camera FoV", kind, map ? m.scores->map_fov : m.scores->point_fov});
  }
  return out;
}

std::vector<Mode> modesOf(const SequenceEvaluation& e) {
  return {{"LiDAR-only", &e.lidar, true}, {"camera-only", &e.camera, false}, {"fused", &e.fused, true}};
}

}  // namespace

std::vector<eval::IouResult> SequenceEvaluation::pointWiseRows() const { return rows(modesOf(*this), "point-wise", false); }

std::vector<eval::IouResult> SequenceEvaluation::pointVsMapRows() const {
  return fused.has_map_truth ? rows(modesOf(*this), "point-vs-map", true) : std::vector<eval::IouResult>{};
}

std::vector<eval::IouResult> SequenceEvaluation::voxelWiseRows() const {
  if (!fused_map) return {};
  return {{"fused map", "voxel-wise", fused_map->cm}, {"camera-only map", "voxel-wise", camera_map->cm}};
}

namespace {

std::string reportOf(const SequenceEvalOptions& o, const SequenceEvaluation& e, std::size_t last, const core::LabelSpace& space,
                     const eval::GroundTruthMap* gt) {
  std::ostringstream report;
  report << "# semfuse eval: " << o.sequence << "\n\n" << e.scans << " scans (" << o.first << " to " << last - 1 << ", every "
         << o.step << "), map voxel " << o.voxel_m << " m, horizon " << (o.horizon ? std::to_string(o.horizon) + " scans" : "infinite")
         << ". Perception: the simulator's error models.\n\n## Point-wise IoU (each point against its ground-truth label)\n\n"
         << eval::iouTableMarkdown(e.pointWiseRows(), space);
  if (gt) {
    report << "\n## Point-vs-map IoU (each point against the ground-truth voxel map, " << gt->voxelSize()
           << " m; static classes only)\n\n" << eval::iouTableMarkdown(e.pointVsMapRows(), space)
           << "\n## Voxel-wise IoU (each observed ground-truth voxel against the map)\n\nCoverage: the fused map observed "
           << e.fused_map->observed << " of " << e.fused_map->gt_voxels << " ground-truth voxels (" << std::fixed << std::setprecision(1)
           << 100 * e.fused_map->coverage() << " %), the camera-only map " << e.camera_map->observed << " ("
           << 100 * e.camera_map->coverage() << " %).\n\n" << eval::iouTableMarkdown(e.voxelWiseRows(), space);
  }
  return report.str();
}

}  // namespace

SequenceEvaluation evaluateSequence(const SequenceEvalOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const io::Sequence seq = io::Sequence::open(o.sequence);
  const OfflinePerception perception(seq, space, o.lidar, feedback);
  const pipeline::ScanFusion sf(seq, space, perception.get());
  const std::size_t last = o.last == 0 ? sf.numScans() : std::min(o.last, sf.numScans());
  if (o.step == 0) throw std::invalid_argument("--step must be positive");
  if (o.first >= last) throw std::out_of_range("--first " + std::to_string(o.first) + ": the sequence has " + std::to_string(sf.numScans()) + " scans");
  const fs::path out(o.out);
  fs::create_directories(out);
  const std::size_t C = space.size();
  // The static ground-truth voxel map, when the simulation wrote one.
  const std::optional<eval::GroundTruthMap> gt = eval::loadGroundTruthMap(seq);
  if (!gt) feedback.line("no gt/voxels.npz in " + o.sequence + ": point-vs-map and voxel-wise results are left out");
  mapping::SemanticMapConfig map_cfg;
  map_cfg.voxel_size_m = o.voxel_m;
  map_cfg.horizon_scans = o.horizon;
  mapping::SemanticMap fused_map(map_cfg, C), camera_map(map_cfg, C);
  SequenceEvaluation e(C);
  const std::size_t total = (last - o.first + o.step - 1) / o.step;
  for (std::size_t s = o.first; s < last; s += o.step) {
    const pipeline::ScanInputs in = sf.load(s);
    // The points in W, de-skewed once: the modes change the distributions, not the points.
    core::PointCloud world_points = in.cloud;
    e.points_outside_trajectory += geometry::deskewToWorld(world_points, seq.trajectory(), sf.lidar().T_B_S);
    std::optional<std::vector<core::ClassId>> map_truth;
    if (gt) map_truth = gt->labelsAt(world_points, geometry::SE3());
    pipeline::FusedScanModes f = sf.fuseAllModes(in, {});
    const std::vector<bool>& fov = f.fused.in_camera;
    const auto* truth = map_truth ? &*map_truth : nullptr;
    e.fused.add(in.cloud.labels, truth, f.fused.cloud.argmaxLabels(), fov);
    e.camera.add(in.cloud.labels, truth, f.camera_only.cloud.argmaxLabels(), fov);
    e.lidar.add(in.cloud.labels, truth, f.lidar_only.cloud.argmaxLabels(), fov);
    f.fused.cloud.positions = world_points.positions;
    f.camera_only.cloud.positions = world_points.positions;
    fusion::dropPointsOutsideCameras(f.camera_only.cloud, fov);  // camera-only has no evidence outside the view
    fused_map.integrate(f.fused.cloud, geometry::SE3());
    camera_map.integrate(f.camera_only.cloud, geometry::SE3());
    ++e.scans;
    feedback.step(e.scans, total, "evaluating");
  }
  if (gt) e.fused_map = eval::mapVsMap(fused_map, *gt), e.camera_map = eval::mapVsMap(camera_map, *gt);
  e.report_md = reportOf(o, e, last, space, gt ? &*gt : nullptr);
  std::vector<eval::IouResult> all = e.pointWiseRows();
  for (const auto& v : {e.pointVsMapRows(), e.voxelWiseRows()}) all.insert(all.end(), v.begin(), v.end());
  e.written = {out / "report.md", out / "iou.csv", out / "metrics.json", out / "iou_point_wise.png"};
  io::atomicWriteText(e.written[0], e.report_md);
  io::atomicWriteText(e.written[1], eval::iouTableCsv(all, space));
  const nlohmann::json metrics = {{"sequence", o.sequence}, {"scans", e.scans}, {"points_outside_trajectory", e.points_outside_trajectory},
                                  {"map", {{"voxels", fused_map.size()}, {"bytes_per_voxel", fused_map.bytesPerVoxel()},
                                           {"gt_coverage", e.fused_map ? e.fused_map->coverage() : 0.0}}},
                                  {"results", nlohmann::json::parse(eval::iouJson(all, space))}};
  io::atomicWriteText(e.written[2], metrics.dump(2) + "\n");
  eval::writeIouBarChart(e.written[3], e.pointWiseRows(), space, "point-wise IoU, " + std::to_string(e.scans) + " scans");
  if (gt) {
    e.written.push_back(out / "iou_point_vs_map.png");
    eval::writeIouBarChart(e.written.back(), e.pointVsMapRows(), space, "point-vs-map IoU, " + std::to_string(e.scans) + " scans");
  }
  e.written.push_back(out / "map.sfmap");
  fused_map.save(e.written.back());
  e.written.push_back(out / "map.ply");
  mapping::writeMapPly(e.written.back(), fused_map, space);
  return e;
}

}  // namespace semfuse::workflows
