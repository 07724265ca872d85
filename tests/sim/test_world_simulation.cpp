#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <fstream>
#include <set>

#include "semfuse/core/error.hpp"
#include "semfuse/core/label_space.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/error_models.hpp"
#include "semfuse/sim/ground_truth.hpp"
#include "semfuse/sim/simulation.hpp"
#include "semfuse/sim/trajectory_gen.hpp"
#include "semfuse/sim/world_gen.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::sim {
namespace {

const core::LabelSpace& space() {
  static const core::LabelSpace s = core::LabelSpace::semfuse15();
  return s;
}

class Presets : public ::testing::TestWithParam<std::string> {};

TEST_P(Presets, EveryClassAppearsAndObjectsAreWellFormed) {
  const World w = generateWorld(presetWorldConfig(GetParam(), 3), space());
  std::set<core::ClassId> classes;
  int persons = 0;
  for (std::size_t i = 0; i < w.objects.size(); ++i) {
    const WorldObject& o = w.objects[i];
    EXPECT_EQ(o.instance_id, i + 1);
    EXPECT_FALSE(o.mesh.empty()) << o.kind;
    for (const auto& v : o.mesh.vertices) ASSERT_TRUE(v.allFinite()) << o.kind;
    classes.insert(o.class_id);
    persons += o.dynamic() && o.class_id == space().id("person");
  }
  // Sky has no geometry: it is what rays that hit nothing see.
  EXPECT_EQ(classes.size(), space().size() - 1);
  EXPECT_FALSE(classes.count(space().id("sky")));
  EXPECT_GE(persons, 10);
}
INSTANTIATE_TEST_SUITE_P(CampusAndDisaster, Presets, ::testing::Values("campus", "disaster"));

TEST(WorldGen, SameSeedSameWorldOtherSeedOtherWorld) {
  const World a = generateWorld(presetWorldConfig("campus", 5), space());
  const World b = generateWorld(presetWorldConfig("campus", 5), space());
  const World c = generateWorld(presetWorldConfig("campus", 6), space());
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    ASSERT_EQ(a.objects[i].mesh.vertices, b.objects[i].mesh.vertices);
  }
  EXPECT_NE(a.triangleCount() + a.objects.size() * 1000, c.triangleCount() + c.objects.size() * 1000);
}

TEST(WorldGen, GrassIsTerrainInTheRealDatasetsConvention) {
  for (const std::string preset : {"campus", "disaster"}) {
    WorldConfig cfg = presetWorldConfig(preset, 4);
    const World presets = generateWorld(cfg, space());
    cfg.grass_class = "terrain";
    const World real = generateWorld(cfg, space());
    const auto veg = space().id("vegetation"), terrain = space().id("terrain");
    // Ground area by class: the grass moves from vegetation to terrain with the lawn's material.
    auto groundArea = [](const World& w, core::ClassId c) {
      double a = 0;
      for (const auto& o : w.objects)
        if (o.kind == "ground" && o.class_id == c) a += o.mesh.area();
      return a;
    };
    EXPECT_GT(groundArea(presets, veg), 0.0) << preset;
    EXPECT_EQ(groundArea(real, veg), 0.0) << preset;
    EXPECT_NEAR(groundArea(real, terrain), groundArea(presets, terrain) + groundArea(presets, veg), 1e-3) << preset;
    const auto lawn = std::find_if(presets.objects.begin(), presets.objects.end(), [&](const WorldObject& o) { return o.kind == "ground" && o.class_id == veg; });
    const auto grass = std::find_if(real.objects.begin(), real.objects.end(), [&](const WorldObject& o) {
      return o.kind == "ground" && o.class_id == terrain && o.material.reflectivity == lawn->material.reflectivity;
    });
    EXPECT_NE(grass, real.objects.end()) << preset;  // the lawn's material, labelled terrain
    // Trees and bushes stay vegetation.
    EXPECT_TRUE(std::any_of(real.objects.begin(), real.objects.end(), [&](const WorldObject& o) { return o.class_id == veg; }));
  }
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("grass_class: lawn\n", "w.yaml"), "grass_class: 'lawn' is not vegetation or terrain");
  EXPECT_EQ(worldConfigFromYaml("grass_class: terrain\n", "w.yaml").grass_class, "terrain");
}

TEST(WorldGen, GroundReliefRaisesCurbsAndRoughensTerrain) {
  WorldConfig cfg = presetWorldConfig("campus", 4);
  cfg.size_m = 120;
  const World flat = generateWorld(cfg, space());
  cfg.ground_relief = true;
  const World relief = generateWorld(cfg, space());
  ASSERT_EQ(flat.objects.size(), relief.objects.size());  // the same world, only its ground changed
  auto heights = [](const World& w, core::ClassId c) {
    std::pair<float, float> r{1e9f, -1e9f};
    for (const auto& o : w.objects)
      if (o.kind == "ground" && o.class_id == c)
        for (const auto& v : o.mesh.vertices) r = {std::min(r.first, v.z()), std::max(r.second, v.z())};
    return r;
  };
  const auto road = heights(relief, space().id("road")), walk = heights(relief, space().id("sidewalk")),
             lawn = heights(relief, space().id("vegetation"));
  EXPECT_FLOAT_EQ(road.second, 0.0f);  // flat; its walls only go down (to lower terrain)
  EXPECT_LE(walk.first, 0.0f);         // the curb's face reaches down to the road
  std::size_t top = 0, all = 0;        // the sidewalk's surface: 12 cm up
  for (const auto& o : relief.objects)
    if (o.kind == "ground" && o.class_id == space().id("sidewalk"))
      for (const auto& v : o.mesh.vertices) top += v.z() == 0.12f, ++all;
  EXPECT_GT(top, all * 7 / 10);
  EXPECT_LT(lawn.first, -0.02f);        // uneven
  EXPECT_GT(lawn.second, 0.12f);
  EXPECT_LE(lawn.second, 0.23f + 1e-4f);
  EXPECT_EQ(heights(flat, space().id("sidewalk")).second, 0.0f);
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("ground_relief: sometimes\n", "w.yaml"), "field 'ground_relief'");
  EXPECT_TRUE(worldConfigFromYaml("ground_relief: true\n", "w.yaml").ground_relief);
}

TEST(WorldGen, RemissionVariationIsAnOptionOfTheRealism) {
  // Off in lidar_realism unless asked; on, the road's readings spread by 0.32 (log) and a
  // car's by 0.56; without lidar_realism it is refused.
  WorldConfig cfg = presetWorldConfig("campus", 4);
  cfg.size_m = 120;
  cfg.lidar_realism = true;
  const auto spread = [](const World& w, core::ClassId c) {
    for (const auto& o : w.objects)
      if (o.class_id == c) return o.material.remission_variation;
    return -1.0f;
  };
  const World plain = generateWorld(cfg, space());
  EXPECT_EQ(spread(plain, space().id("road")), 0.0f);
  cfg.remission_variation = true;
  const World varied = generateWorld(cfg, space());
  EXPECT_FLOAT_EQ(spread(varied, space().id("road")), 0.32f);
  EXPECT_FLOAT_EQ(spread(varied, space().id("car")), 0.56f);
  EXPECT_TRUE(worldConfigFromYaml("lidar_realism: true\nremission_variation: true\n", "w.yaml").remission_variation);
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("remission_variation: true\n", "w.yaml"), "remission_variation: needs lidar_realism");
}

TEST(WorldGen, BadWorldFilesNameTheField) {
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("preset: city\n", "w.yaml"), "preset");
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("preset: campus\nsize_m: 10\n", "w.yaml"), "size_m");
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("persons: many\n", "w.yaml"), "field 'persons'");
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("trees: 4\n", "w.yaml"), "field 'trees' is not a world setting");
  SEMFUSE_EXPECT_THROW_WITH(worldConfigFromYaml("[1, 2]\n", "w.yaml"), "YAML map");
  const WorldConfig c = worldConfigFromYaml("preset: disaster\nseed: 9\npersons: 20\n", "w.yaml");
  EXPECT_EQ(c.seed, 9u);
  EXPECT_EQ(c.persons, 20);
  EXPECT_DOUBLE_EQ(c.size_m, 160.0);
}

TEST(TrajectoryGen, FlightsStayInTheEnvelopeAndDrivesOnTheRoad) {
  const World w = generateWorld(presetWorldConfig("campus", 2), space());
  FlightConfig f;
  f.duration_s = 40;
  const geometry::Trajectory flight = generateFlight(w, f);
  EXPECT_GE(flight.size(), static_cast<std::size_t>(40 * 100));
  for (std::size_t k = 1; k < flight.size(); ++k) {
    const auto& a = flight.samples()[k - 1];
    const auto& b = flight.samples()[k];
    const double z = b.T_W_B.translation().z();
    ASSERT_GE(z, f.min_altitude_m - 1e-9);
    ASSERT_LE(z, f.max_altitude_m + 1e-9);
    const double v = (b.T_W_B.translation() - a.T_W_B.translation()).norm() / (b.stamp_s - a.stamp_s);
    ASSERT_LE(v, f.max_speed_mps * 1.05) << "at t = " << b.stamp_s;
    ASSERT_TRUE(w.bounds.contains(b.T_W_B.translation().head<2>()));
  }
  DriveConfig d;
  d.duration_s = 20;
  const geometry::Trajectory drive = generateDrive(w, d);
  for (const auto& s : drive.samples()) {
    ASSERT_EQ(s.T_W_B.translation().z(), 0.0);
    // On a road: within the road half-width of some street centre line.
    double dist = 1e9;
    for (double x : w.street_x_m) dist = std::min(dist, std::abs(s.T_W_B.translation().x() - x));
    for (double y : w.street_y_m) dist = std::min(dist, std::abs(s.T_W_B.translation().y() - y));
    ASSERT_LT(dist, 0.5 * w.road_width_m);
  }
}

TEST(TrajectoryGen, ADriveOnAWideRoadKeepsItsOuterLane) {
  // A 16 m road and a lane 6 m right of the centre: the car keeps 6 m from the centre line
  // on the straights; a lane off the road is named, with the road's width.
  WorldConfig c = presetWorldConfig("campus", 2);
  c.road_width_m = 16;
  const World w = generateWorld(c, space());
  DriveConfig d;
  d.duration_s = 20;
  d.lane_offset_m = 6;
  std::vector<double> offsets;
  const geometry::Trajectory drive = generateDrive(w, d);
  for (const auto& s : drive.samples()) {
    double dist = 1e9;
    for (double x : w.street_x_m) dist = std::min(dist, std::abs(s.T_W_B.translation().x() - x));
    for (double y : w.street_y_m) dist = std::min(dist, std::abs(s.T_W_B.translation().y() - y));
    ASSERT_LT(dist, 0.5 * w.road_width_m);
    offsets.push_back(dist);
  }
  std::nth_element(offsets.begin(), offsets.begin() + offsets.size() / 2, offsets.end());
  EXPECT_NEAR(offsets[offsets.size() / 2], 6.0, 0.3);
  d.lane_offset_m = 8.5;
  SEMFUSE_EXPECT_THROW_WITH(generateDrive(w, d), "off the 16.0");
  d.lane_offset_m = std::nan("");
  SEMFUSE_EXPECT_THROW_WITH(generateDrive(w, d), "lane_offset_m: must be finite");
}

TEST(GroundTruth, VoxelMapLabelsTheStaticWorld) {
  World w;
  WorldObject ground;
  ground.instance_id = 1;
  ground.class_id = 0;
  ground.mesh = makeQuad({0, 0}, {2, 1}, 0.0f);
  w.objects.push_back(ground);
  WorldObject box;
  box.instance_id = 2;
  box.class_id = 2;
  box.mesh = makeBox({0.5f, 0.5f, 0.5f});
  box.mesh.transform(placeAt(1.25, 0.5, 0.0));
  w.objects.push_back(box);
  const GroundTruthVoxels gt = voxelizeStaticWorld(w, 0.25, 15);
  std::size_t ground_voxels = 0, box_voxels = 0;
  for (std::size_t i = 0; i < gt.index.size(); ++i) {
    if (gt.index[i].z() == -1) {
      ++ground_voxels;
      EXPECT_EQ(gt.label[i], 0);
    } else {
      ++box_voxels;
      EXPECT_EQ(gt.label[i], 2);
      EXPECT_GE(gt.index[i].z(), 0);
      EXPECT_LE(gt.index[i].z(), 2);
    }
  }
  EXPECT_EQ(ground_voxels, 8u * 4u);  // 2 m x 1 m at 0.25 m
  EXPECT_GT(box_voxels, 8u);
}

SimulationConfig tinyConfig() {
  SimulationConfig cfg;
  cfg.world = presetWorldConfig("campus", 4);
  cfg.world.size_m = 120;
  cfg.duration_s = 0.3;
  cfg.rig = SensorRig::uav(512);
  for (auto& c : cfg.rig.cameras) {  // small images keep the test quick
    auto& k = c.model.intrinsics;
    k.width /= 4, k.height /= 4, k.fx /= 4, k.fy /= 4, k.cx = (k.cx + 0.5) / 4 - 0.5, k.cy = (k.cy + 0.5) / 4 - 0.5;
  }
  return cfg;
}

std::map<std::string, std::string> folderContents(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out[std::filesystem::relative(e.path(), dir).string()] = io::readTextFile(e.path());
  }
  return out;
}

TEST(Simulation, SameSeedGivesByteIdenticalSequences) {
  test::TempDir dir;
  const SimulationConfig cfg = tinyConfig();
  const SimulationStats a = runSimulation(cfg, space(), dir / "a");
  runSimulation(cfg, space(), dir / "b");
  EXPECT_EQ(a.scans, 3u);
  EXPECT_EQ(a.camera_frames, 9u);
  const auto fa = folderContents(dir / "a"), fb = folderContents(dir / "b");
  ASSERT_EQ(fa.size(), fb.size());
  for (const auto& [name, bytes] : fa) EXPECT_TRUE(bytes == fb.at(name)) << name << " differs";
  SimulationConfig other = cfg;
  other.noise_seed = 99;
  runSimulation(other, space(), dir / "c");
  EXPECT_NE(io::readTextFile(dir / "a" / "lidar" / "os0-128" / "000001.npz"),
            io::readTextFile(dir / "c" / "lidar" / "os0-128" / "000001.npz"));
}

TEST(Simulation, SequenceReadsBackWithGroundTruth) {
  test::TempDir dir;
  runSimulation(tinyConfig(), space(), dir.path());
  const io::Sequence seq = io::Sequence::open(dir.path());
  ASSERT_EQ(seq.manifest().lidars.size(), 1u);
  ASSERT_EQ(seq.manifest().cameras.size(), 3u);
  const auto& lidar = seq.manifest().lidars[0];
  EXPECT_EQ(lidar.stamps_s.size(), 3u);
  const io::RangeScan scan = seq.readScan(lidar, 2);
  EXPECT_NEAR(scan.stamp_s(), 0.2, 1e-9);
  EXPECT_GT(scan.validReturns(), 5000u);
  const auto& cam = seq.manifest().camera("rgb_top");
  EXPECT_EQ(seq.readCameraImage(cam, "rgb", 0).type(), CV_8UC3);
  EXPECT_EQ(seq.readCameraImage(cam, "depth", 0).type(), CV_16UC1);
  EXPECT_EQ(seq.readCameraImage(seq.manifest().camera("thermal"), "thermal", 0).type(), CV_16UC1);
  EXPECT_TRUE(seq.trajectory().covers(0.3));
  std::vector<Eigen::Vector3i> voxels;
  std::vector<core::ClassId> labels;
  seq.readGroundTruthVoxels(voxels, labels);
  EXPECT_GT(voxels.size(), 100000u);
  // A broken manifest names the field at fault.
  std::string manifest = io::readTextFile(dir / "sequence.yaml");
  manifest.replace(manifest.find("rate_hz"), 7, "rate_xx");
  io::atomicWriteText(dir / "sequence.yaml", manifest);
  SEMFUSE_EXPECT_THROW_WITH(io::Sequence::open(dir.path()), "field 'lidars[0].rate_hz' missing");
}

// The live simulation renders on read what runSimulation records: the same stamps, and the
// same scans and frames up to the files' quantisation.
TEST(Simulation, LiveSimulationReadsWhatTheRecordingHolds) {
  test::TempDir dir;
  SimulationConfig cfg = tinyConfig();
  cfg.rgb_jpeg_quality = 0;  // lossless, to compare pixels
  runSimulation(cfg, space(), dir.path());
  const io::Sequence rec = io::Sequence::open(dir.path());
  std::atomic<int> tampered{0};
  LiveSimulationOptions opt;
  opt.tamper_scan = [&](std::size_t scan, io::RangeScan& s) {
    if (scan == 1) s.range_m[5] = std::numeric_limits<float>::quiet_NaN(), s.range_m[6] = -1.0f, ++tampered;
  };
  const io::Sequence live = simulateLive(cfg, space(), opt);
  EXPECT_FALSE(live.hasGroundTruthVoxels());
  const auto& l = rec.manifest().lidars[0];
  // The same stamps, to the manifest's printed precision.
  const auto same = [](const std::vector<double>& a, const std::vector<double>& b, const std::string& what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-9) << what << " " << i;
  };
  same(live.manifest().lidars[0].stamps_s, l.stamps_s, l.name);
  ASSERT_EQ(live.manifest().cameras.size(), rec.manifest().cameras.size());
  for (std::size_t c = 0; c < rec.manifest().cameras.size(); ++c) {
    same(live.manifest().cameras[c].stamps_s, rec.manifest().cameras[c].stamps_s, rec.manifest().cameras[c].name);
  }
  for (std::size_t k = 0; k < l.stamps_s.size(); ++k) {
    const io::RangeScan a = rec.readScan(l, k), b = live.readScan(live.manifest().lidars[0], k);
    ASSERT_EQ(a.range_m.size(), b.range_m.size());
    EXPECT_EQ(a.label, b.label);
    EXPECT_EQ(a.intensity, b.intensity);
    std::size_t off = 0;
    for (std::size_t i = 0; i < a.range_m.size(); ++i) off += std::fabs(a.range_m[i] - b.range_m[i]) > 0.5 * l.range_unit_m + 1e-6;
    // Scan 1's two tampered ranges became no return, and were counted.
    EXPECT_EQ(off, k == 1 ? (a.range_m[5] > 0) + (a.range_m[6] > 0) : 0u) << "scan " << k;
    if (k == 1) {
      EXPECT_EQ(b.range_m[5], 0.0f);
      EXPECT_EQ(b.range_m[6], 0.0f);
    }
  }
  EXPECT_EQ(tampered, 1);
  EXPECT_EQ(live.nonFiniteRanges(), 2u);
  for (const auto& cam : rec.manifest().cameras) {
    const auto& lc = live.manifest().camera(cam.name);
    for (std::size_t i = 0; i < cam.stamps_s.size(); ++i) {
      for (const char* what : {"rgb", "depth", "thermal", "label", "instance"}) {
        cv::Mat a;
        try {
          a = rec.readCameraImage(cam, what, i);
        } catch (const core::FileError&) {
          continue;  // this camera has no such image
        }
        const cv::Mat b = live.readCameraImage(lc, what, i);
        ASSERT_EQ(a.size(), b.size()) << cam.name << " " << what;
        EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << cam.name << " " << what << " frame " << i;
      }
      EXPECT_EQ(rec.readBoxes(cam, i).size(), live.readBoxes(lc, i).size());
    }
  }
  SEMFUSE_EXPECT_THROW_WITH(live.readCameraImage(live.manifest().camera("thermal"), "rgb", 0), "camera 'thermal' has no rgb image");
}

TEST(Simulation, RgbAsJpegIsRecordedAndReadBack) {
  test::TempDir dir;
  SimulationConfig cfg = tinyConfig();
  cfg.rgb_jpeg_quality = 90;
  runSimulation(cfg, space(), dir / "jpg");
  cfg.rgb_jpeg_quality = 0;
  runSimulation(cfg, space(), dir / "png");
  EXPECT_TRUE(std::filesystem::exists(dir / "png/cameras/rgb_top/rgb/000000.png"));
  const io::Sequence seq = io::Sequence::open(dir / "jpg");
  const auto& cam = seq.manifest().camera("rgb_top");
  EXPECT_EQ(cam.rgb_jpeg_quality, 90);
  EXPECT_TRUE(std::filesystem::exists(dir / "jpg/cameras/rgb_top/rgb/000000.jpg"));
  EXPECT_TRUE(std::filesystem::exists(dir / "jpg/cameras/rgb_top/depth/000000.png"));
  EXPECT_EQ(seq.readCameraImage(cam, "rgb", 0).type(), CV_8UC3);
}

TEST(ErrorModels, PerfectSettingsReproduceTheGroundTruthAndRecallFallsWithSize) {
  cv::Mat label(240, 320, CV_8UC1, cv::Scalar(6));
  label(cv::Rect(40, 40, 120, 80)).setTo(2);
  SegmentationErrorConfig perfect;
  perfect.confusion_rate = 0;
  perfect.blobs_per_frame = 0;
  perfect.jitter = 0;
  perfect.border_blur_px = 0;
  const SegmentationErrorModel seg(perfect, space());
  const auto pred = seg.apply(label, cv::Mat(), {}, 0).argmaxLabels();
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) ASSERT_EQ(pred[v * 320 + u], label.at<std::uint8_t>(v, u));
  // The default model errs, but far from everywhere.
  const auto noisy = SegmentationErrorModel({}, space()).apply(label, cv::Mat(), {}, 0).argmaxLabels();
  std::size_t wrong = 0;
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) wrong += noisy[v * 320 + u] != label.at<std::uint8_t>(v, u);
  // An all-vegetation background is the worst case: every pixel is confusable.
  EXPECT_GT(wrong, 240u * 320u / 100);
  EXPECT_LT(wrong, 240u * 320u / 2);

  const DetectionErrorModel det({}, space());
  core::Detection2D small, large;
  small.class_id = large.class_id = space().id("person");
  small.box = {0, 0, 5, 10};
  large.box = {0, 0, 20, 60};
  EXPECT_LT(det.detectionProbability(small), 0.15f);
  EXPECT_GT(det.detectionProbability(large), 0.9f);
  large.visible_fraction = 0.3f;
  EXPECT_LT(det.detectionProbability(large), 0.3f);
  const DetectionErrorModel thermal(DetectionErrorConfig::thermal(), space());
  EXPECT_GT(thermal.detectionProbability(small), 0.4f);  // warm persons stay visible
}

}  // namespace
}  // namespace semfuse::sim
