// The workflows on a short simulated flight with its ground truth: label propagation, and
// running the pipeline with its evaluation, whose results are read by name.
#include <gtest/gtest.h>

#include <algorithm>

#include <nlohmann/json.hpp>

#include "semfuse/eval/map_eval.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/workflows/bag_io.hpp"
#include "semfuse/workflows/label_propagation.hpp"
#include "semfuse/workflows/labelprop_experiment.hpp"
#include "semfuse/workflows/lidar_network.hpp"
#include "semfuse/workflows/real_data.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"
#include "test_utils/simulated_flight.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::workflows {
namespace {

class Flight : public test::SimulatedFlight<Flight> {
 protected:
  static void SetUpTestSuite() {
    sim::SimulationConfig cfg = campus(1.6, true);
    cfg.rig = sim::SensorRig::uav(512);
    simulate(cfg);
  }
};

TEST_F(Flight, LabelPropagationWritesConfidentPseudoLabelsForEveryScan) {
  // Label propagation (Sec. 3.5) on the same flight: the camera-only map's pseudo-labels,
  // against the simulator's ground truth, and as files that read back.
  const pipeline::ScanFusion sf(*sequence_, *space_, *perception_);
  test::TempDir out;
  LabelPropagationConfig cfg;
  const LabelPropagationStats st = propagateLabels(sf, *space_, cfg, out.path());
  const std::size_t scans = sf.numScans();
  EXPECT_EQ(st.scans_written, scans);
  EXPECT_GT(st.map_voxels, 1000u);
  std::printf("label propagation on a 1.6 s flight: %.1f %% of the points labelled, accuracy %.1f %%, mIoU %.1f %%, %zu ground labels cleared\n",
              100.0 * st.labels.labelled / st.labels.points, 100 * st.quality.accuracy(), 100 * st.quality.meanIou(), st.ground.reset);
  // Floors from seeds 1-5 (scripts/seed-sweep.sh; the lowest less 3 points): labelled 36.0,
  // 29.6, 34.1, 32.8, 35.2 % of the points; accuracy 95.9, 98.5, 96.6, 98.7, 98.7 %.
  EXPECT_GT(st.coverage(), 0.266);
  EXPECT_GT(st.quality.accuracy(), 0.929);
  EXPECT_EQ(st.labels.labelled + st.labels.low_confidence + st.labels.no_voxel, st.labels.points);
  std::size_t labelled_in_files = 0, points_in_files = 0;
  for (std::size_t s = 0; s < scans; ++s) {
    char name[32];
    std::snprintf(name, sizeof name, "%06zu", s);
    const auto labels = io::readKittiLabels(out.path() / "sequences" / "00" / "labels" / (std::string(name) + ".label"));
    const auto bin = io::readKittiBin(out.path() / "sequences" / "00" / "velodyne" / (std::string(name) + ".bin"));
    ASSERT_EQ(labels.size(), bin.size());
    points_in_files += labels.size();
    for (const auto& l : labels) labelled_in_files += l.semantic != 0;
  }
  EXPECT_EQ(points_in_files, st.labels.points);
  EXPECT_EQ(labelled_in_files, st.labels.labelled - st.ground.reset);  // the reset clears labels after counting
  EXPECT_TRUE(std::filesystem::exists(out.path() / "sequences" / "00" / "poses.txt"));
  // The single-scan variant labels far fewer points: one view is rarely confident.
  cfg.source = PseudoLabelSource::kSingleScan;
  test::TempDir out2;
  const LabelPropagationStats single = propagateLabels(sf, *space_, cfg, out2.path());
  EXPECT_LT(single.labels.labelled, st.labels.labelled);
  SEMFUSE_EXPECT_THROW_WITH(parsePseudoLabelSource("lidar-map"), "camera-map, fused-map, single-scan");
}

TEST_F(Flight, RunAndEvaluateGivesEveryResultByNameAndWritesThem) {
  RunOptions o;
  o.sequence = flightDir().string();
  o.out = (dir_->path() / "run").string();
  o.playback = pipeline::Playback::kFast;
  o.clouds_every = 5;
  o.images_every = 0;
  std::size_t total_scans = 0, progress_calls = 0;
  std::string said;
  Feedback fb;
  fb.say = [&](const std::string& line) { said += line; };
  fb.progress = [&](std::size_t, std::size_t total, const char* phase) {
    EXPECT_STREQ(phase, "pipeline");
    total_scans = total;
    ++progress_calls;
  };
  const RunSummary s = runAndEvaluate(o, *space_, fb);
  const RunEvaluation& ev = s.evaluation;
  EXPECT_NE(said.find("as fast as possible"), std::string::npos) << said;
  EXPECT_EQ(total_scans, s.timing.scans_out);
  EXPECT_EQ(progress_calls, s.timing.scans_out);
  // The flight has point labels, a ground-truth map and labelled camera frames: every group.
  ASSERT_TRUE(ev.fused.has_point_truth && ev.fused.has_map_truth && ev.lidar.has_map_truth && ev.has_pixel_truth);
  ASSERT_TRUE(ev.map.has_value());
  EXPECT_GT(ev.map->observed, 0u);
  // The simulator's LiDAR model is fused with the cameras' error models: inside the cameras'
  // view the fused cloud is better than the LiDAR alone (the paper's Table 3).
  std::printf("run on a 1.6 s flight: camera-FoV mIoU LiDAR %.1f %%, fused %.1f %% (points), fused %.1f %% (point-vs-map)\n",
              100 * ev.lidar.point_fov.meanIou(), 100 * ev.fused.point_fov.meanIou(), 100 * ev.fused.map_fov.meanIou());
  // Floors from seeds 1-5 (scripts/seed-sweep.sh; docs/testing.md: the lowest less 3 points,
  // a difference less 1): fused over the LiDAR in the FoV +26.7, +35.7, +39.1, +38.3, +15.0;
  // fused point-vs-map 53.3, 63.4, 73.3, 75.8, 52.1 %.
  EXPECT_GT(ev.fused.point_fov.meanIou(), ev.lidar.point_fov.meanIou() + 0.14);
  EXPECT_GT(ev.fused.map_fov.meanIou(), 0.491);
  // The rows are the typed results under their display names, and metrics.json holds them.
  const auto rows = ev.allRows();
  ASSERT_EQ(rows.size(), 4u + 3u + 1u + 2u);
  EXPECT_EQ(rows[3].name, "fused, camera FoV");
  EXPECT_DOUBLE_EQ(rows[3].cm.meanIou(), ev.fused.point_fov.meanIou());
  const auto metrics = nlohmann::json::parse(io::readTextFile(dir_->path() / "run" / "metrics.json"));
  ASSERT_EQ(metrics.at("results").size(), rows.size());
  EXPECT_NEAR(metrics.at("results")[3].at("miou").get<double>(), ev.fused.point_fov.meanIou(), 1e-12);
  EXPECT_GT(metrics.at("map").at("voxels").get<std::size_t>(), 1000u);
  for (const char* f : {"map.sfmap", "map.ply", "iou.csv", "timing.csv", "config.yaml", "report/index.html", "clouds/scan_000000_fused.ply"}) {
    EXPECT_TRUE(std::filesystem::exists(dir_->path() / "run" / f)) << f;
  }
  EXPECT_NE(s.report_md.find("## Voxel-wise IoU of the semantic map"), std::string::npos);
  // The compact map (40 B a voxel) evaluates as the full one, to 0.1 points of mIoU.
  const auto full_bytes = std::filesystem::file_size(dir_->path() / "run" / "map.sfmap");
  const auto compact_bytes = std::filesystem::file_size(dir_->path() / "run" / "map_compact.sfmap");
  const mapping::SemanticMap compact = mapping::SemanticMap::load(dir_->path() / "run" / "map_compact.sfmap");
  const auto gt = eval::loadGroundTruthMap(*sequence_);
  ASSERT_TRUE(gt);
  const eval::MapVsMap c = eval::mapVsMap(compact, *gt);
  std::printf("map: %zu voxels, full %.1f MB (%.0f B a voxel), compact %.1f MB (%.1f B a voxel); voxel-wise mIoU %.2f %% full, %.2f %% compact\n",
              compact.size(), full_bytes / 1e6, double(full_bytes) / compact.size(), compact_bytes / 1e6, double(compact_bytes) / compact.size(),
              100 * ev.map->cm.meanIou(), 100 * c.cm.meanIou());
  EXPECT_LE(double(compact_bytes) / compact.size(), 40.5);  // 40 B and the header
  EXPECT_NEAR(c.cm.meanIou(), ev.map->cm.meanIou(), 1e-3);
}

TEST_F(Flight, ExportedBagReadsBackAsTheSameSequence) {
  // export-bag, then the bag through its topic mapping: the scans, images, boxes, poses and
  // the ground-truth map come back as the sequence folder has them.
  ExportBagOptions e;
  e.sequence = flightDir().string();
  e.out = (dir_->path() / "flight.mcap").string();
  e.compression = io::mcap::Compression::kLz4;
  const ExportBagSummary sum = exportBag(e);
  EXPECT_GT(sum.messages, 100u);
  const io::Sequence bag = io::openBag(sum.bag, io::readBagTopics(sum.topics));
  const auto& a = sequence_->manifest();
  const auto& b = bag.manifest();
  ASSERT_EQ(b.lidars.size(), 1u);
  ASSERT_EQ(b.cameras.size(), a.cameras.size());
  const auto& la = a.lidars[0];
  const auto& lb = b.lidars[0];
  ASSERT_EQ(lb.stamps_s.size(), la.stamps_s.size());
  EXPECT_EQ(lb.height, la.height);
  EXPECT_NEAR((lb.T_B_S.translation() - la.T_B_S.translation()).norm(), 0.0, 1e-9);
  for (std::size_t k = 0; k < la.stamps_s.size(); ++k) {
    EXPECT_NEAR(lb.stamps_s[k], la.stamps_s[k], 1e-6);
    const io::RangeScan sa = sequence_->readScan(la, k), sb = bag.readScan(lb, k);
    ASSERT_EQ(sa.range_m.size(), sb.range_m.size());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < sa.range_m.size(); ++i) {
      differ += std::abs(sa.range_m[i] - sb.range_m[i]) > 1e-3f || sa.label[i] != sb.label[i] || sa.intensity[i] != sb.intensity[i];
    }
    EXPECT_EQ(differ, 0u) << "scan " << k;
    for (int u = 0; u < sa.width; u += 97) EXPECT_NEAR(sb.column_time_s[u], sa.column_time_s[u], 1e-6);
  }
  for (std::size_t c = 0; c < a.cameras.size(); ++c) {
    ASSERT_EQ(b.cameras[c].stamps_s.size(), a.cameras[c].stamps_s.size()) << a.cameras[c].name;
    EXPECT_EQ(b.cameras[c].intrinsics.fx, a.cameras[c].intrinsics.fx);
    const std::size_t k = a.cameras[c].stamps_s.size() / 2;
    for (const char* what : {"rgb", "depth", "label", "thermal"}) {
      const bool rgbd = a.cameras[c].kind == io::CameraKind::kRgbd;
      if (rgbd == (std::string(what) == "thermal")) continue;
      const cv::Mat ia = sequence_->readCameraImage(a.cameras[c], what, k), ib = bag.readCameraImage(b.cameras[c], what, k);
      EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0.0) << a.cameras[c].name << " " << what;
    }
    const auto ba = sequence_->readBoxes(a.cameras[c], k), bb = bag.readBoxes(b.cameras[c], k);
    ASSERT_EQ(ba.size(), bb.size());
    for (std::size_t i = 0; i < ba.size(); ++i) {
      EXPECT_EQ(ba[i].class_id, bb[i].class_id);
      EXPECT_EQ(ba[i].instance, bb[i].instance);
      EXPECT_NEAR(ba[i].box.x_min, bb[i].box.x_min, 1e-3);
      EXPECT_NEAR(*ba[i].visible_fraction, *bb[i].visible_fraction, 1e-6);
    }
  }
  EXPECT_NEAR((bag.trajectory().poseAt(la.stamps_s[3]).translation() - sequence_->trajectory().poseAt(la.stamps_s[3]).translation()).norm(), 0.0, 1e-9);
  std::vector<Eigen::Vector3i> va, vb;
  std::vector<core::ClassId> ca, cb;
  sequence_->readGroundTruthVoxels(va, ca);
  ASSERT_TRUE(bag.hasGroundTruthVoxels());
  bag.readGroundTruthVoxels(vb, cb);
  EXPECT_EQ(va, vb);
  EXPECT_EQ(ca, cb);

  // The pipeline from the bag gives the results it gives from the folder, and records its
  // outputs into a bag that reads back.
  RunOptions o;
  o.sequence = flightDir().string();
  o.out = (dir_->path() / "run-folder").string();
  o.clouds_every = o.images_every = 0;
  o.playback = pipeline::Playback::kFast;
  const RunSummary from_folder = runAndEvaluate(o, *space_);
  o.bag = e.out;
  o.out = (dir_->path() / "run-bag").string();
  o.record = (dir_->path() / "out.mcap").string();
  const RunSummary from_bag = runAndEvaluate(o, *space_);
  const auto ra = from_folder.evaluation.allRows(), rb = from_bag.evaluation.allRows();
  ASSERT_EQ(ra.size(), rb.size());
  // Points carry float coordinates through the bag (the folder: ranges in 4 mm units), so a
  // point may fall into the next voxel: equal to within 0.05 points.
  for (std::size_t i = 0; i < ra.size(); ++i) EXPECT_NEAR(ra[i].cm.meanIou(), rb[i].cm.meanIou(), 5e-4) << ra[i].kind << " " << ra[i].name;
  const io::mcap::Reader rec(o.record);
  std::map<std::string, std::size_t> count;
  for (const auto& m : rec.messages()) ++count[rec.channels().at(m.channel).topic];
  EXPECT_EQ(count["/semfuse/cloud"], from_bag.timing.scans_out);
  EXPECT_EQ(count["/semfuse/map"], 1u);
  EXPECT_EQ(count["/semfuse/rgb_top/labels"] + count["/semfuse/rgb_bottom/labels"], from_bag.timing.images_out);
  const auto cloud = io::ros::decode<io::ros::PointCloud2>(rec.read(rec.messages()[1]));
  EXPECT_NE(cloud.field("confidence"), nullptr);
}

TEST_F(Flight, RunAndEvaluateNamesABadConfig) {
  RunOptions o;
  o.sequence = flightDir().string();
  o.out = (dir_->path() / "bad").string();
  o.adjust = [](pipeline::PipelineConfig& c) { c.speed = -1; };
  SEMFUSE_EXPECT_THROW_WITH(runAndEvaluate(o, *space_), "'playback.speed' must be positive");
}

TEST(LabelpropExperiment, TheCommittedConfigHoldsTheTable5ArmsAndBothModes) {
  const ExperimentConfig c = loadExperimentConfig(std::filesystem::path(SEMFUSE_CONFIG_DIR) / "experiments" / "labelprop.yaml");
  // The paper's Table 5 rows, AdaBN, Table 4's 1024-column row, two confidence thresholds,
  // self-training and its control.
  ASSERT_EQ(c.arms.size(), 17u);
  EXPECT_EQ(c.arms.front().id, "source");
  EXPECT_FALSE(c.arms.front().trained);
  EXPECT_TRUE(c.arms[1].adabn);
  EXPECT_FALSE(c.arms[1].trained);
  std::size_t camera_map = 0, without_intensity = 0;
  for (const ExperimentArm& a : c.arms) {
    camera_map += a.pseudo == PseudoLabelSource::kCameraMap;
    without_intensity += !a.intensity;
  }
  EXPECT_EQ(camera_map, 8u);
  EXPECT_EQ(without_intensity, 6u);
  const ExperimentArm& best = c.arms[11];
  EXPECT_EQ(best.id, "camera-map-nointensity");
  EXPECT_DOUBLE_EQ(best.paper_miou, 63.2);
  EXPECT_EQ(best.subsample, 0);  // the recipe's: 512 x 64
  EXPECT_EQ(c.training.subsample, 2);
  EXPECT_DOUBLE_EQ(best.min_confidence, 0.8);  // the paper's
  const ExperimentArm& wide = c.arms[12];
  EXPECT_EQ(wide.id, "camera-map-nointensity-1024");
  EXPECT_EQ(wide.subsample, 1);  // the OS0-128's 1024 x 128
  EXPECT_FALSE(wide.intensity);
  EXPECT_DOUBLE_EQ(wide.paper_miou, 60.7);
  EXPECT_DOUBLE_EQ(c.arms[13].min_confidence, 0.5);
  EXPECT_DOUBLE_EQ(c.arms[14].min_confidence, 0.95);
  for (const std::size_t k : {15, 16}) {
    EXPECT_EQ(c.arms[k].init, "camera-map");
    EXPECT_EQ(c.arms[k].epochs, 10);
    EXPECT_TRUE(c.arms[k].virtual_scans && c.arms[k].intensity);
  }
  EXPECT_EQ(c.arms[15].pseudo, PseudoLabelSource::kFusedMap);  // the camera-map network's own fused map
  EXPECT_EQ(c.arms[16].pseudo, PseudoLabelSource::kCameraMap);
  const ExperimentSizes& full = c.modes.at("full");
  const ExperimentSizes& quick = c.modes.at("quick");
  ASSERT_EQ(full.held_out.size(), 2u);
  EXPECT_EQ(full.held_out[1].name(), "disaster-1");
  EXPECT_EQ(full.epochs, 5);
  EXPECT_EQ(full.repeats, 3);  // issue 23: at least 3 seeds for the main arms
  EXPECT_EQ(quick.repeats, 2);
  EXPECT_EQ(quick.source_scans, 4u);
  std::vector<std::string> repeated;
  for (const ExperimentArm& a : c.arms) {
    if (a.repeated) repeated.push_back(a.id);
  }
  EXPECT_EQ(repeated, (std::vector<std::string>{"source+virtual", "single-scan", "camera-map", "camera-map-nointensity"}));
  EXPECT_EQ(c.virtual_drive.name(), "campus-6");
  EXPECT_DOUBLE_EQ(c.training.augment.translate_xy_m, 2.0);
}

TEST(LabelpropExperiment, RepeatedArmsGiveTheMeanAndTheSampleSpread) {
  // By hand: 30, 34, 38 % -> mean 34 %, sample sd sqrt((4^2 + 0 + 4^2) / 2) = 4 points.
  const MeanSpread m = meanSpread({0.30, 0.34, 0.38});
  EXPECT_EQ(m.n, 3u);
  EXPECT_NEAR(m.mean, 0.34, 1e-12);
  EXPECT_NEAR(m.sd, 0.04, 1e-12);
  EXPECT_DOUBLE_EQ(m.min, 0.30);
  EXPECT_DOUBLE_EQ(m.max, 0.38);
  const MeanSpread one = meanSpread({0.5});
  EXPECT_EQ(one.n, 1u);
  EXPECT_DOUBLE_EQ(one.mean, 0.5);
  EXPECT_DOUBLE_EQ(one.sd, 0.0);  // one run has no spread, not a NaN
  // Table 4 sums the runs' confusion matrices: two runs of one class each, 1 of 2 right and 2 of 2.
  ArmResult arm;
  arm.runs.emplace_back(2, 1);
  arm.runs.emplace_back(2, 2);
  arm.runs[0].lidar_pvm.add(0, 0);
  arm.runs[0].lidar_pvm.add(0, 1);
  arm.runs[1].lidar_pvm.add(0, 0, 2);
  const eval::ConfusionMatrix pooled = arm.pooled(&ArmRun::lidar_pvm);
  EXPECT_EQ(pooled.at(0, 0), 3u);
  EXPECT_EQ(pooled.at(0, 1), 1u);
  // Run 1: class 0's IoU 1 / (1 + 1) (class 1 is absent from the truth: out of the mean); run 2: 1.
  EXPECT_NEAR(arm.lidarPvm().mean, (0.5 + 1.0) / 2, 1e-12);
}

TEST(LabelpropExperiment, BadConfigsAndUnknownArmsAreNamed) {
  test::TempDir dir;
  const std::string committed = io::readTextFile(std::filesystem::path(SEMFUSE_CONFIG_DIR) / "experiments" / "labelprop.yaml");
  int files = 0;
  // The committed config with one edit, in a file of its own.
  const auto edited = [&](const std::string& from, const std::string& to) {
    std::string text = committed;
    const auto at = text.find(from);
    if (at == std::string::npos) {
      ADD_FAILURE() << "the committed config has no '" << from << "'";
    } else {
      text.replace(at, from.size(), to);
    }
    const auto path = dir.path() / ("edited-" + std::to_string(files++) + ".yaml");
    io::atomicWriteText(path, text);
    return path;
  };
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("held_out: [campus-1, disaster-1]", "held_out: [campus, disaster-1]")),
                            "'modes.full.held_out': 'campus' is not a world and a seed");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("pseudo: fused-map", "pseudo: lidar-map")), "'arms[4].pseudo'");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("  subsample: 2", "  subsampling: 2")), "'training.subsampling': not a setting here");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("trained: false,", "trained: false, repeated: true,")),
                            "'arms[0].repeated': only a trained arm");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("repeats: 2", "repeats: 0")),
                            "'modes.quick': virtual_every, stats_every, epochs and repeats");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("id: single-scan,", "id: single/scan,")), "'arms[6].id': 'single/scan' names a folder");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("subsample: 1,", "subsample: -1,")), "'arms[12].subsample': must be 1 or more");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("min_confidence: 0.5", "min_confidence: 1.5")),
                            "'arms[13].min_confidence': must be in (0, 1]");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("trained: false, adabn: true", "trained: true, adabn: true")),
                            "'arms[1].adabn': is an arm without training");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("trained: false, paper_miou: 27.8", "trained: false, adabn: true, paper_miou: 27.8")),
                            "'arms[0]': must be the source arm (not trained, no pseudo-labels, no AdaBN)");
  // A start from another arm's network: a trained arm listed before, a positive schedule.
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("min_confidence: 0.5}", "min_confidence: 0.5, init: source}")),
                            "'arms[13].init': 'source' is not a trained arm listed before it");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("min_confidence: 0.5}", "min_confidence: 0.5, init: camera-map-c0.95}")),
                            "'arms[13].init': 'camera-map-c0.95' is not a trained arm listed before it");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("min_confidence: 0.5}", "min_confidence: 0.5, epochs: -2}")),
                            "'arms[13].epochs': must be positive");
  SEMFUSE_EXPECT_THROW_WITH(loadExperimentConfig(edited("trained: false, adabn: true", "trained: false, adabn: true, init: camera-map")),
                            "'arms[1].init': starts a training: the arm must be trained");
  const ExperimentConfig chained = loadExperimentConfig(edited("min_confidence: 0.95}", "min_confidence: 0.95, init: camera-map-c0.5, epochs: 3}"));
  EXPECT_EQ(chained.arms[14].init, "camera-map-c0.5");
  EXPECT_EQ(chained.arms[14].epochs, 3);
  // An unknown arm is named with the arms there are, before anything is simulated.
  ExperimentOptions o;
  o.config = (std::filesystem::path(SEMFUSE_CONFIG_DIR) / "experiments" / "labelprop.yaml").string();
  o.out = (dir.path() / "exp").string();
  o.source_model = (dir.path() / "none.pt").string();
  o.arms = {"camera-map", "no-such-arm"};
  SEMFUSE_EXPECT_THROW_WITH(runLabelpropExperiment(o, core::LabelSpace::semfuse15()), "unknown arm 'no-such-arm' (one of source, source-adabn, source+virtual,");
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "exp"));
}

/// A committed model YAML with its ../shared paths pointed at the shared folder the test found.
std::string rebasedModelConfig(const std::filesystem::path& shared_data, const std::string& name, const std::filesystem::path& dir) {
  std::string text = io::readTextFile(std::filesystem::path(SEMFUSE_CONFIG_DIR) / "models" / name);
  const std::string from = "../shared/", to = shared_data.parent_path().string() + "/";
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) text.replace(at, from.size(), to);
  io::atomicWriteText(dir / name, text);
  return (dir / name).string();
}

TEST(KittiFrame, RealNetworksFusedIntoTheScanAreScoredPerBox) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // KITTI object frame 000008 with ESPNetv2 s = 1.0 at its config's scale 1.0 and the tiled
  // FastestDet, camera-only fusion (tests/cli/real_data.sh runs the command's defaults, s =
  // 2.0 at the focal-length rule's scale, on all four frames). docs/perception.md measures
  // 93.3 % of the car boxes' points labelled car, every box at 89 % or more, all six boxes
  // detected, and 6.4 % of the other camera points labelled car; the floors sit a little under.
  test::TempDir dir;
  KittiFrameOptions o;
  o.kitti = (data / "kitti_object_000008").string();
  o.segmenter = rebasedModelConfig(data, "espnetv2_s1.0.yaml", dir.path());
  o.detector = rebasedModelConfig(data, "fastestdet_tiled.yaml", dir.path());
  o.out = (dir.path() / "out").string();
  o.image_scale = "config";
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const KittiFrameResult r = runKittiFrame(o, space);
  EXPECT_EQ(r.image_scale, 1.0);
  const BoxScores& bs = r.scores;
  ASSERT_EQ(bs.boxes.size(), 6u);  // six cars; the DontCare regions are not scored
  std::size_t detected = 0;
  for (const BoxScore& b : bs.boxes) {
    EXPECT_EQ(b.cls, "car");
    ASSERT_GT(b.points, 0u);
    EXPECT_GE(static_cast<double>(b.labelled) / b.points, 0.85) << "box " << b.index << " at " << b.distance_m << " m";
    detected += b.detected;
  }
  EXPECT_GE(detected, 5u);
  const auto [car_points, car_labelled] = bs.classes.at("car");
  EXPECT_GE(static_cast<double>(car_labelled) / car_points, 0.88);
  EXPECT_LE(bs.outsideShare(), 0.08);
  EXPECT_GT(bs.outside, 10000u);
  EXPECT_EQ(r.fusion.points, 17238u);  // the scan's points, every one accounted for
  // metrics.json holds the same figures.
  const auto m = nlohmann::json::parse(io::readTextFile(dir.path() / "out" / "metrics.json"));
  EXPECT_EQ(m.at("classes").at("car").at("labelled").get<std::size_t>(), car_labelled);
  EXPECT_EQ(m.at("boxes").size(), bs.boxes.size());
  EXPECT_DOUBLE_EQ(m.at("outside_labelled_car").get<double>(), bs.outsideShare());
  EXPECT_EQ(m.at("image_scale").get<double>(), 1.0);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "out" / "000008_cloud_labels.png"));
  // A frame that is not there is an error naming the file.
  o.frame = "999999";
  SEMFUSE_EXPECT_THROW_WITH(runKittiFrame(o, space), "999999.png");
}

TEST(KittiLabelprop, RealFramesArePseudoLabelledInTheCameraOnly) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // Label propagation on real data: frame 000008 (its scan is cropped to the camera) and
  // 000003 (a whole turn), camera-only pseudo-labels at the paper's 80 % and at 95 %.
  test::TempDir dir;
  KittiPseudoLabelOptions o;
  o.frames = {(data / "kitti_object_000008" / "000008").string(), (data / "kitti_object_more" / "000003").string()};
  o.segmenter = rebasedModelConfig(data, "espnetv2_s1.0.yaml", dir.path());
  o.detector = rebasedModelConfig(data, "fastestdet_tiled.yaml", dir.path());
  o.out = (dir.path() / "c0.8").string();
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const KittiPseudoLabelResult r = pseudoLabelKittiFrames(o, space);
  ASSERT_EQ(r.frames.size(), 2u);
  EXPECT_EQ(r.frames[0].points, 17238u);
  const std::filesystem::path seq = dir.path() / "c0.8" / "sequences" / "00";
  for (std::size_t k = 0; k < 2; ++k) {
    const KittiPseudoLabelFrame& f = r.frames[k];
    // Every point is written, labelled only inside the camera's view, most of it labelled.
    const std::string name = k == 0 ? "000000" : "000001";
    const core::PointCloud scan = io::readKittiBin(seq / "velodyne" / (name + ".bin"));
    ASSERT_EQ(scan.size(), f.points);
    const auto labels = io::readKittiLabels(seq / "labels" / (name + ".label"), f.points);
    const std::size_t labelled = static_cast<std::size_t>(std::count_if(labels.begin(), labels.end(), [](const io::KittiLabel& l) { return l.semantic != 0; }));
    EXPECT_EQ(labelled, f.labels.labelled - f.ground.reset);
    EXPECT_LE(labelled, f.in_camera);
    EXPECT_GE(static_cast<double>(labelled) / f.in_camera, 0.5) << f.frame;
    EXPECT_LT(f.in_camera, f.points * (k == 0 ? 1.01 : 0.4)) << f.frame;  // a whole turn: the camera sees a quarter
    EXPECT_GT(f.class_points[space.id("road")], 1000u) << f.frame;
    EXPECT_GT(f.class_points[space.id("car")], 100u) << f.frame;
    // A whole turn's rings survive the round trip (a KITTI file's point order), as training
    // needs; 000008's crop does not give its 64 beams by its order and goes by elevation.
    if (k == 1) {
      EXPECT_TRUE(scan.hasRings()) << f.frame;
    }
  }
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "c0.8" / "pictures" / "1_pseudo_labels.png"));
  const auto j = nlohmann::json::parse(io::readTextFile(dir.path() / "c0.8" / "kitti_labelprop.json"));
  EXPECT_EQ(j.at("frames").at(1).at("confident").get<std::size_t>(), r.frames[1].labels.labelled);
  EXPECT_EQ(j.at("frames").at(1).at("labelled").get<std::size_t>(), r.frames[1].labels.labelled - r.frames[1].ground.reset);
  // A stricter threshold labels fewer points, never more.
  o.min_confidence = 0.95;
  o.frames.resize(1);
  o.out = (dir.path() / "c0.95").string();
  const KittiPseudoLabelResult strict = pseudoLabelKittiFrames(o, space);
  EXPECT_LT(strict.frames[0].labels.labelled, r.frames[0].labels.labelled);
  // Bad input: a frame that is not there names its file; a frame without a folder, a bad threshold.
  o.frames = {(data / "kitti_object_more" / "999999").string()};
  SEMFUSE_EXPECT_THROW_WITH(pseudoLabelKittiFrames(o, space), "999999.png");
  o.frames = {"000001"};
  SEMFUSE_EXPECT_THROW_WITH(pseudoLabelKittiFrames(o, space), "is not FOLDER/FRAME");
  o.frames = {(data / "kitti_object_more" / "000001").string()};
  o.min_confidence = 1.5;
  SEMFUSE_EXPECT_THROW_WITH(pseudoLabelKittiFrames(o, space), "min_confidence must be in (0, 1]");
}

TEST(KittiLabelprop, SelfTrainingLabelsThePointsOutsideTheCameraByTheNetwork) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // A second round on 000003 (a whole turn): the committed network for real scans labels the
  // points no camera sees; the camera's points keep the camera-only labels.
  test::TempDir dir;
  KittiPseudoLabelOptions o;
  o.frames = {(data / "kitti_object_more" / "000003").string()};
  o.segmenter = rebasedModelConfig(data, "espnetv2_s1.0.yaml", dir.path());
  o.detector = rebasedModelConfig(data, "fastestdet_tiled.yaml", dir.path());
  o.out = (dir.path() / "camera").string();
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const KittiPseudoLabelFrame camera = pseudoLabelKittiFrames(o, space).frames.at(0);
  o.lidar_model = (std::filesystem::path(SEMFUSE_MODELS_DIR) / "lidar" / "real_labelprop_hdl64" / "best.pt").string();
  o.out = (dir.path() / "self").string();
  const KittiPseudoLabelFrame self = pseudoLabelKittiFrames(o, space).frames.at(0);
  EXPECT_EQ(self.labels.labelled, camera.labels.labelled);
  EXPECT_EQ(self.labels.low_confidence, camera.labels.low_confidence);
  EXPECT_EQ(camera.outside.labelled, 0u);
  const std::size_t outside = self.points - self.in_camera;
  EXPECT_EQ(self.outside.labelled + self.outside.low_confidence, outside);
  EXPECT_GT(self.outside.labelled, outside / 10) << "the network is confident on a part of the turn (20 % measured)";
  EXPECT_LT(self.outside.labelled, outside);
  const auto read = [&](const char* sub) {
    return io::readKittiLabels(dir.path() / sub / "sequences" / "00" / "labels" / "000000.label", self.points);
  };
  const auto a = read("camera"), b = read("self");
  std::size_t added = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].semantic != 0) {
      ASSERT_EQ(b[i].semantic, a[i].semantic) << "point " << i << ": a camera label changed";
    } else {
      added += b[i].semantic != 0;
    }
  }
  EXPECT_EQ(added + camera.labels.labelled - camera.ground.reset, self.labels.labelled + self.outside.labelled - self.ground.reset);
  const auto j = nlohmann::json::parse(io::readTextFile(dir.path() / "self" / "kitti_labelprop.json"));
  EXPECT_EQ(j.at("frames").at(0).at("outside_confident").get<std::size_t>(), self.outside.labelled);
  EXPECT_EQ(j.at("lidar_model").get<std::string>(), o.lidar_model);
  // A network that is not there names its file, before anything is written.
  o.lidar_model = (dir.path() / "missing.pt").string();
  o.out = (dir.path() / "bad").string();
  SEMFUSE_EXPECT_THROW_WITH(pseudoLabelKittiFrames(o, space), "missing.pt");
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "bad"));
}

TEST(Segment, ThePlyHoldsTheNetworksAnswerNotTheScansLabels) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // A labelled real scan through the default network: the PLY's classes are the network's
  // argmax with its probabilities, and they disagree with the labels where the IoU says so.
  test::TempDir dir;
  SegmentOptions o;
  o.model.model = (std::filesystem::path(SEMFUSE_MODELS_DIR) / "lidar" / "real_labelprop_hdl64" / "best.pt").string();
  o.input = (data / "semantickitti_seq04" / "velodyne" / "000000.bin").string();
  o.labels = (data / "semantickitti_seq04" / "labels" / "000000.label").string();
  o.out = dir.path().string();
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const SegmentResult r = segmentScan(o, space);
  ASSERT_TRUE(r.truth.has_value());
  const auto cols = io::readPlyColumns(dir.path() / "000000_pred.ply");
  const auto column = [&](const std::string& name) -> const std::vector<double>& {
    for (const auto& c : cols) {
      if (c.name == name) return c.values;
    }
    throw std::runtime_error("no PLY column " + name);
  };
  const auto& label = column("label");
  std::vector<const std::vector<double>*> prob;
  for (std::size_t k = 0; k < space.size(); ++k) prob.push_back(&column("prob_" + std::to_string(k)));
  ASSERT_EQ(label.size(), r.points);
  const auto truth = io::readKittiLabels(o.labels, r.points);
  const auto& mapping = space.mapping("semantickitti");
  eval::ConfusionMatrix cm(space.size());
  std::size_t unknown = 0;
  for (std::size_t i = 0; i < label.size(); ++i) {
    const auto c = static_cast<core::ClassId>(label[i]);
    if (c == core::kUnknownClass) {
      ++unknown;
    } else {
      // The class is the most probable one.
      for (std::size_t k = 0; k < space.size(); ++k) ASSERT_GE((*prob[c])[i], (*prob[k])[i]) << "point " << i;
    }
    cm.add(mapping.map(truth[i].semantic), c);
  }
  EXPECT_EQ(unknown, r.without_pixel);
  // The same confusion as the one segment reports: the file holds what was scored.
  EXPECT_NEAR(cm.meanIou(), r.truth->meanIou(), 1e-12);
  EXPECT_LT(cm.accuracy(), 0.9) << "the labels, not the answer, were written";
}

}  // namespace
}  // namespace semfuse::workflows
