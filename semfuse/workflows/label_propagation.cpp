#include "semfuse/workflows/label_propagation.hpp"

#include <limits>
#include <stdexcept>

#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/io/kitti_export.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/workflows/lidar_network.hpp"

#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

namespace semfuse::workflows {

const char* pseudoLabelSourceName(PseudoLabelSource s) {
  switch (s) {
    case PseudoLabelSource::kCameraMap: return "camera-map";
    case PseudoLabelSource::kFusedMap: return "fused-map";
    case PseudoLabelSource::kSingleScan: return "single-scan";
  }
  return "?";
}

PseudoLabelSource parsePseudoLabelSource(const std::string& name) {
  for (const auto s : {PseudoLabelSource::kCameraMap, PseudoLabelSource::kFusedMap, PseudoLabelSource::kSingleScan}) {
    if (name == pseudoLabelSourceName(s)) return s;
  }
  throw std::invalid_argument("pseudo-label source '" + name + "' is not one of camera-map, fused-map, single-scan");
}

void LabelPropagationConfig::validate() const {
  if (!(min_confidence > 0 && min_confidence <= 1)) throw std::invalid_argument("label propagation: min_confidence must be in (0, 1]");
  if (!(voxel_m > 0)) throw std::invalid_argument("label propagation: voxel_m must be positive");
  if (every == 0) throw std::invalid_argument("label propagation: every must be positive");
  ground.validate();
}

namespace {

/// Pseudo-labels after the ground reset, counted against the ground truth, written.
void finishScan(const LabelPropagationConfig& cfg, const core::LabelSpace& space, const core::PointCloud& cloud_L,
                const core::PointCloud& cloud_W, std::vector<core::ClassId> labels, const geometry::SE3& T_W_L, double stamp_s,
                std::size_t scan, io::KittiSequenceWriter& writer, LabelPropagationStats& st) {
  if (cfg.ground_reset) {
    const labelprop::GroundResetStats g = labelprop::groundReset(cloud_W, labels, space, cfg.ground);
    st.ground.cells += g.cells;
    st.ground.cells_fitted += g.cells_fitted;
    st.ground.ground_points += g.ground_points;
    st.ground.reset += g.reset;
  }
  for (std::size_t i = 0; i < labels.size() && i < cloud_L.labels.size(); ++i) {
    const core::ClassId gt = cloud_L.labels[i];
    if (gt >= space.size()) continue;
    ++st.gt_points;
    if (labels[i] == core::kUnknownClass) continue;
    ++st.gt_points_labelled;
    st.quality.add(gt, labels[i]);
  }
  writer.writeScan(scan, cloud_L, labels, T_W_L, stamp_s);
  ++st.scans_written;
}

}  // namespace

LabelPropagationStats propagateLabels(const pipeline::ScanFusion& fusion, const core::LabelSpace& space, const LabelPropagationConfig& cfg,
                                      const std::filesystem::path& out_dir,
                                      const std::function<void(std::size_t, std::size_t, const char*)>& progress) {
  cfg.validate();
  const io::Sequence& seq = fusion.sequence();
  const io::LidarStream& lidar = fusion.lidar();
  const std::size_t n = fusion.numScans(), C = space.size();
  LabelPropagationStats st(C);
  io::KittiSequenceWriter writer(out_dir, cfg.sequence_id, space);
  fusion::CloudFusionConfig fuse_cfg;
  fuse_cfg.mode = cfg.source == PseudoLabelSource::kFusedMap ? fusion::FusionMode::kFused : fusion::FusionMode::kCameraOnly;
  const auto T_W_L = [&](std::size_t s) { return seq.trajectory().poseAt(lidar.stamps_s[s]) * lidar.T_B_S; };
  // Pass 1: every scan fused (camera-only or fused) and integrated into the flight's map;
  // for single-scan labels, the pseudo-labels straight from the scan's own fusion.
  mapping::SemanticMapConfig map_cfg;
  map_cfg.voxel_size_m = cfg.voxel_m;
  map_cfg.horizon_scans = 0;  // the whole flight, no horizon
  mapping::SemanticMap map(map_cfg, C);
  for (std::size_t s = 0; s < n; ++s) {
    if (cfg.source == PseudoLabelSource::kSingleScan && s % cfg.every != 0) continue;  // no map to feed
    const pipeline::ScanInputs in = fusion.load(s);
    pipeline::FusedScan f = fusion.fuse(in, fuse_cfg);
    core::PointCloud world = f.cloud;
    geometry::deskewToWorld(world, seq.trajectory(), lidar.T_B_S);
    if (cfg.source == PseudoLabelSource::kSingleScan) {
      if (s % cfg.every == 0) {
        auto labels = labelprop::pseudoLabelsFromCloud(f.cloud, cfg.min_confidence, &f.in_camera, &st.labels);
        finishScan(cfg, space, in.cloud, world, std::move(labels), T_W_L(s), lidar.stamps_s[s], s, writer, st);
      }
    } else {
      if (cfg.source == PseudoLabelSource::kCameraMap) fusion::dropPointsOutsideCameras(world, f.in_camera);
      map.integrate(world, geometry::SE3());
    }
    ++st.scans_mapped;
    if (progress) progress(s + 1, n, cfg.source == PseudoLabelSource::kSingleScan ? "labelling" : "mapping");
  }
  st.map_voxels = map.size();
  // Pass 2: every scan's points labelled from the map.
  if (cfg.source != PseudoLabelSource::kSingleScan) {
    for (std::size_t s = 0; s < n; s += cfg.every) {
      const core::PointCloud cloud = io::rangeScanToCloud(seq.readScan(lidar, s), lidar);
      core::PointCloud world = cloud;
      geometry::deskewToWorld(world, seq.trajectory(), lidar.T_B_S);
      auto labels = labelprop::pseudoLabelsFromMap(map, world, cfg.min_confidence, mapping::Horizon::kInfinite, &st.labels);
      finishScan(cfg, space, cloud, world, std::move(labels), T_W_L(s), lidar.stamps_s[s], s, writer, st);
      if (progress) progress(s + 1, n, "labelling");
    }
  }
  writer.finish();
  return st;
}

FlightLabelPropagationResult propagateFlightLabels(const FlightLabelPropagation& job, const core::LabelSpace& space, const Feedback& feedback) {
  const LabelPropagationConfig& cfg = job.config;
  if (cfg.source == PseudoLabelSource::kFusedMap && job.lidar.model.empty()) {
    throw std::invalid_argument("--source fused-map needs --lidar-model (the fused map's LiDAR term)");
  }
  const io::Sequence seq = io::Sequence::open(job.sequence);
  // Only the fused map has a LiDAR term; the other sources take the camera semantics alone.
  const OfflinePerception perception(seq, space, cfg.source == PseudoLabelSource::kFusedMap ? job.lidar : LidarModelChoice{}, feedback);
  const pipeline::ScanFusion sf(seq, space, perception.get());
  const auto st = propagateLabels(sf, space, cfg, job.out, feedback.progress);
  std::ostringstream md;
  md << std::fixed << std::setprecision(1);
  md << "# Pseudo-labels of " << job.sequence << "\n\nSource: " << std::string(pseudoLabelSourceName(cfg.source)) << ", confidence >= " << cfg.min_confidence
     << ", ground reset " << (cfg.ground_reset ? "on" : "off") << "; " << st.scans_written << " scans written of "
     << st.scans_mapped << " fused, map of " << st.map_voxels << " voxels (" << std::setprecision(3) << std::defaultfloat
     << cfg.voxel_m << " m).\n\n" << std::fixed << std::setprecision(1)
     << "- labelled: " << 100.0 * st.labels.labelled / std::max<std::size_t>(1, st.labels.points) << " % of the points ("
     << st.labels.low_confidence << " below the confidence, " << st.labels.no_voxel << " unobserved)\n"
     << "- ground reset: " << st.ground.reset << " labels cleared on " << st.ground.ground_points << " ground points ("
     << st.ground.cells_fitted << " of " << st.ground.cells << " cells fitted)\n"
     << "- coverage of the points with ground truth: " << 100 * st.coverage() << " %; accuracy of the labels given: "
     << 100 * st.quality.accuracy() << " %\n\n"
     << "## Pseudo-labels against the ground truth (labelled points only)\n\n"
     << eval::iouTableMarkdown({{"pseudo-labels", "point-wise", st.quality}}, space);
  const std::filesystem::path out(job.out);
  io::atomicWriteText(out / "labelprop.md", md.str());
  nlohmann::json j = {{"sequence", job.sequence},
                      {"source", std::string(pseudoLabelSourceName(cfg.source))},
                      {"min_confidence", cfg.min_confidence},
                      {"ground_reset", cfg.ground_reset},
                      {"scans_written", st.scans_written},
                      {"points", st.labels.points},
                      {"labelled", st.labels.labelled},
                      {"low_confidence", st.labels.low_confidence},
                      {"unobserved", st.labels.no_voxel},
                      {"ground_reset_cleared", st.ground.reset},
                      {"coverage", st.coverage()},
                      {"accuracy", st.quality.accuracy()},
                      {"quality", nlohmann::json::parse(eval::iouJson({{"pseudo-labels", "point-wise", st.quality}}, space))}};
  io::atomicWriteText(out / "labelprop.json", j.dump(2) + "\n");
  return {st, md.str()};
}

}  // namespace semfuse::workflows
