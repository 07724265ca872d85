// `semfuse eval`: a sequence's scans through perception and fusion (LiDAR-only,
// camera-only, fused), integrated into the semantic voxel map, and measured against the
// simulator's ground truth: point-wise, point-vs-map (paper Sec. 4.2) and voxel-wise, over
// all points and in the camera FoV. Writes report.md, iou.csv, metrics.json, bar charts,
// and the map (map.sfmap, map.ply).
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/mapping/map_export.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"

namespace semfuse::apps {
namespace {

struct EvalOptions {
  std::string sequence, out;
  std::size_t first = 0, last = 0, step = 1;  ///< last = 0: to the end
  double voxel_m = 0.25;
  std::size_t horizon = 0;
  LidarModelOptions lidar;
};

void run(const EvalOptions& o, const core::LabelSpace& space) {
  const io::Sequence seq = io::Sequence::open(o.sequence);
  pipeline::ScanFusion sf(seq, space);
  std::optional<perception::LidarSegmenter> net;
  attachLidarModel(sf, net, o.lidar);
  const std::size_t last = o.last == 0 ? sf.numScans() : std::min(o.last, sf.numScans());
  if (o.step == 0) throw std::invalid_argument("--step must be positive");
  if (o.first >= last) throw std::out_of_range("--first " + std::to_string(o.first) + ": the sequence has " + std::to_string(sf.numScans()) + " scans");
  const std::filesystem::path out(o.out);
  std::filesystem::create_directories(out);
  const std::size_t C = space.size();
  // The static ground-truth voxel map, when the simulation wrote one.
  const std::optional<eval::GroundTruthMap> gt = eval::loadGroundTruthMap(seq);
  if (!gt) {
    std::cout << "no gt/voxels.npz in " << o.sequence << ": point-vs-map and voxel-wise results are left out\n";
  }
  const char* names[] = {"LiDAR-only", "camera-only", "fused"};
  const fusion::FusionMode modes[] = {fusion::FusionMode::kLidarOnly, fusion::FusionMode::kCameraOnly, fusion::FusionMode::kFused};
  auto cms = [&] { return std::vector<eval::ConfusionMatrix>(3, eval::ConfusionMatrix(C)); };
  std::vector<eval::ConfusionMatrix> pw_all = cms(), pw_fov = cms(), pm_all = cms(), pm_fov = cms();
  mapping::SemanticMapConfig map_cfg;
  map_cfg.voxel_size_m = o.voxel_m;
  map_cfg.horizon_scans = o.horizon;
  mapping::SemanticMap fused_map(map_cfg, C), camera_map(map_cfg, C);
  std::size_t scans = 0, outside = 0;
  const std::size_t total = (last - o.first + o.step - 1) / o.step;
  ProgressBar bar("evaluating", total);
  for (std::size_t s = o.first; s < last; s += o.step) {
    const pipeline::ScanInputs in = sf.load(s);
    // The points in W, de-skewed once: the modes change the distributions, not the points.
    core::PointCloud world_points = in.cloud;
    outside += geometry::deskewToWorld(world_points, seq.trajectory(), sf.lidar().T_B_S);
    std::vector<bool> fov;
    for (int m = 2; m >= 0; --m) {  // fused first: its camera mask serves all three
      fusion::CloudFusionConfig cfg;
      cfg.mode = modes[m];
      pipeline::FusedScan f = sf.fuse(in, cfg);
      if (m == 2) fov = f.in_camera;
      const std::vector<core::ClassId> pred = f.cloud.argmaxLabels();
      const eval::PointSelection in_fov{&fov};
      eval::addPointWise(pw_all[m], f.cloud, pred);
      eval::addPointWise(pw_fov[m], f.cloud, pred, in_fov);
      core::PointCloud& world = f.cloud;
      world.positions = world_points.positions;
      if (gt) {
        eval::addPointVsMap(pm_all[m], *gt, world, geometry::SE3(), pred);
        eval::addPointVsMap(pm_fov[m], *gt, world, geometry::SE3(), pred, in_fov);
      }
      if (m == 0) continue;
      if (m == 1) {  // the camera-only map keeps the FoV points only (the rest is uniform)
        for (std::size_t i = 0; i < world.size(); ++i) {
          if (!fov[i]) world.positions[i].setConstant(std::numeric_limits<float>::quiet_NaN());
        }
      }
      (m == 2 ? fused_map : camera_map).integrate(world, geometry::SE3());
    }
    ++scans;
    bar.update(scans);
  }
  bar.finish();
  // Camera-only has no evidence outside the FoV: its all-points rows are not a measure.
  std::vector<eval::IouResult> point_wise, point_vs_map, voxel_wise;
  for (int m = 0; m < 3; ++m) {
    if (m != 1) point_wise.push_back({std::string(names[m]) + ", all points", "point-wise", pw_all[m]});
    point_wise.push_back({std::string(names[m]) + ", camera FoV", "point-wise", pw_fov[m]});
    if (gt) {
      if (m != 1) point_vs_map.push_back({std::string(names[m]) + ", all points", "point-vs-map", pm_all[m]});
      point_vs_map.push_back({std::string(names[m]) + ", camera FoV", "point-vs-map", pm_fov[m]});
    }
  }
  std::optional<eval::MapVsMap> fused_vs_gt, camera_vs_gt;
  if (gt) {
    fused_vs_gt = eval::mapVsMap(fused_map, *gt);
    camera_vs_gt = eval::mapVsMap(camera_map, *gt);
    voxel_wise.push_back({"fused map", "voxel-wise", fused_vs_gt->cm});
    voxel_wise.push_back({"camera-only map", "voxel-wise", camera_vs_gt->cm});
  }
  std::ostringstream report;
  report << "# semfuse eval: " << o.sequence << "\n\n" << scans << " scans (" << o.first << " to " << last - 1 << ", every "
         << o.step << "), map voxel " << o.voxel_m << " m, horizon " << (o.horizon ? std::to_string(o.horizon) + " scans" : "infinite")
         << ". Perception: the simulator's error models.\n\n## Point-wise IoU (each point against its ground-truth label)\n\n"
         << eval::iouTableMarkdown(point_wise, space);
  if (gt) {
    report << "\n## Point-vs-map IoU (each point against the ground-truth voxel map, " << gt->voxelSize()
           << " m; static classes only)\n\n" << eval::iouTableMarkdown(point_vs_map, space)
           << "\n## Voxel-wise IoU (each observed ground-truth voxel against the map)\n\nCoverage: the fused map observed "
           << fused_vs_gt->observed << " of " << fused_vs_gt->gt_voxels << " ground-truth voxels (" << std::fixed << std::setprecision(1)
           << 100 * fused_vs_gt->coverage() << " %), the camera-only map " << camera_vs_gt->observed << " ("
           << 100 * camera_vs_gt->coverage() << " %).\n\n" << eval::iouTableMarkdown(voxel_wise, space);
  }
  std::vector<eval::IouResult> all = point_wise;
  all.insert(all.end(), point_vs_map.begin(), point_vs_map.end());
  all.insert(all.end(), voxel_wise.begin(), voxel_wise.end());
  std::vector<std::filesystem::path> written = {out / "report.md", out / "iou.csv", out / "metrics.json", out / "iou_point_wise.png"};
  io::atomicWriteText(written[0], report.str());
  io::atomicWriteText(written[1], eval::iouTableCsv(all, space));
  nlohmann::json metrics = {{"sequence", o.sequence}, {"scans", scans}, {"points_outside_trajectory", outside},
                            {"map", {{"voxels", fused_map.size()}, {"bytes_per_voxel", fused_map.bytesPerVoxel()},
                                     {"gt_coverage", fused_vs_gt ? fused_vs_gt->coverage() : 0.0}}},
                            {"results", nlohmann::json::parse(eval::iouJson(all, space))}};
  io::atomicWriteText(written[2], metrics.dump(2) + "\n");
  eval::writeIouBarChart(written[3], point_wise, space, "point-wise IoU, " + std::to_string(scans) + " scans");
  if (gt) {
    written.push_back(out / "iou_point_vs_map.png");
    eval::writeIouBarChart(written.back(), point_vs_map, space, "point-vs-map IoU, " + std::to_string(scans) + " scans");
  }
  written.push_back(out / "map.sfmap");
  fused_map.save(written.back());
  written.push_back(out / "map.ply");
  mapping::writeMapPly(written.back(), fused_map, space);
  std::cout << report.str() << "\n";
  for (const auto& p : written) std::cout << p.string() << "\n";
}

}  // namespace

void addEvalCommand(CLI::App& app, const GlobalOptions& global) {
  auto* cmd = app.add_subcommand("eval", "Measure LiDAR-only, camera-only and fused segmentation and the semantic map of a sequence against its ground truth (paper Sec. 4.2)");
  auto o = std::make_shared<EvalOptions>();
  cmd->add_option("--sequence", o->sequence, "sequence folder")->required();
  cmd->add_option("--out", o->out, "output folder")->required();
  cmd->add_option("--first", o->first, "first scan")->capture_default_str();
  cmd->add_option("--last", o->last, "one past the last scan (0: to the end)")->capture_default_str();
  cmd->add_option("--step", o->step, "every step-th scan")->capture_default_str();
  cmd->add_option("--voxel", o->voxel_m, "map voxel size, metres")->capture_default_str();
  cmd->add_option("--horizon", o->horizon, "map time horizon in scans (0: infinite)")->capture_default_str();
  addLidarModelOptions(cmd, o->lidar);
  cmd->callback([o, &global] { run(*o, loadLabelSpace(global)); });
}

}  // namespace semfuse::apps
