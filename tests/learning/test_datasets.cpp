// Training data for the LiDAR network: the SemanticKITTI layout in both label encodings,
// augmentation, label images, and training configurations, on good and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "semfuse/core/error.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/learning/train_config.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::learning {
namespace {

namespace fs = std::filesystem;

DatasetSource source(const fs::path& root, LabelEncoding enc = LabelEncoding::kSemfuse, std::size_t every = 1) {
  DatasetSource s;
  s.root = root;
  s.encoding = enc;
  s.every = every;
  return s;
}

core::PointCloud line(std::size_t n) {
  core::PointCloud c;
  for (std::size_t i = 0; i < n; ++i) c.push_back({static_cast<float>(i + 1), 0.5f, -1.0f}, 0.0f, static_cast<float>(i), 0);
  return c;
}

/// ROOT/sequences/00 with two scans of 3 points; labels in the semfuse encoding (id + 1).
void writeTinyKitti(const fs::path& root, const std::vector<std::uint16_t>& semantic) {
  for (int s = 0; s < 2; ++s) {
    const fs::path dir = root / "sequences" / "00";
    io::writeKittiBin(dir / "velodyne" / ("00000" + std::to_string(s) + ".bin"), line(3));
    std::vector<io::KittiLabel> l;
    for (auto id : semantic) l.push_back({id, 0});
    io::writeKittiLabels(dir / "labels" / ("00000" + std::to_string(s) + ".label"), l);
  }
}

TEST(Datasets, ReadsBothLabelEncodings) {
  test::TempDir dir;
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  writeTinyKitti(dir / "sf", {0, 1, 12});  // unlabelled, road, car (semfuse15 ids + 1)
  const ScanDataset a = ScanDataset::load({source(dir / "sf")}, space);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a[0].cloud.labels, (std::vector<core::ClassId>{core::kUnknownClass, 0, 11}));
  EXPECT_FALSE(a.sensorProjection());
  const auto f = a.classFrequencies();
  EXPECT_DOUBLE_EQ(f[0], 0.5);
  EXPECT_DOUBLE_EQ(f[11], 0.5);

  writeTinyKitti(dir / "sk", {40, 10, 0});  // raw SemanticKITTI: road, car, unlabeled
  const ScanDataset b = ScanDataset::load({source(dir / "sk", LabelEncoding::kSemanticKitti, 2)}, space);
  ASSERT_EQ(b.size(), 1u);  // every 2nd scan
  EXPECT_EQ(b[0].cloud.labels[0], *space.find("road"));
  EXPECT_EQ(b[0].cloud.labels[1], *space.find("car"));
  EXPECT_EQ(b[0].cloud.labels[2], core::kUnknownClass);
  // One sequence folder on its own (velodyne/ and labels/ in it), as the real scans come.
  const ScanDataset one = ScanDataset::load({source(dir / "sk" / "sequences" / "00", LabelEncoding::kSemanticKitti)}, space);
  ASSERT_EQ(one.size(), 2u);
  EXPECT_EQ(one[0].cloud.labels, b[0].cloud.labels);
  DatasetSource with_ids = source(dir / "sk" / "sequences" / "00", LabelEncoding::kSemanticKitti);
  with_ids.sequences = {"00"};
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load({with_ids}, space), "takes no sequence ids");
}

TEST(Datasets, AMixTakesTheStatedNumberOfEvenlySpacedScansFromEachSource) {
  // Three sources of 30, 90 and 12 scans mixed in comparable amounts (paper Sec. 3.5): at
  // most 10 of each, evenly spaced; a source with fewer gives all it has.
  test::TempDir dir;
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const auto write = [&](const std::string& name, int scans, std::uint16_t label) {
    for (int s = 0; s < scans; ++s) {
      char stem[16];
      std::snprintf(stem, sizeof stem, "%06d", s % 1000000);
      const fs::path seq = dir / name / "sequences" / "00";
      io::writeKittiBin(seq / "velodyne" / (std::string(stem) + ".bin"), line(2));
      io::writeKittiLabels(seq / "labels" / (std::string(stem) + ".label"), {{label, 0}, {label, 0}});
    }
  };
  write("source", 30, 1);   // road
  write("virtual", 90, 3);  // building
  write("pseudo", 6, 12);   // car
  std::vector<DatasetSource> mix = {source(dir / "source"), source(dir / "virtual"), source(dir / "pseudo")};
  for (auto& m : mix) m.scans = 10;
  const ScanDataset set = ScanDataset::load(mix, space);
  std::map<core::ClassId, std::size_t> per_source;
  for (std::size_t k = 0; k < set.size(); ++k) ++per_source[set[k].cloud.labels[0]];
  EXPECT_EQ(per_source[0], 10u);
  EXPECT_EQ(per_source[2], 10u);
  EXPECT_EQ(per_source[11], 6u);
  EXPECT_EQ(set.size(), 26u);
  // Evenly spaced over the whole source: the virtual scans 0, 9, 18, ..., 81.
  EXPECT_NE(set[10].name.find("000000.bin"), std::string::npos);
  EXPECT_NE(set[19].name.find("000081.bin"), std::string::npos);
  // Combined with every: 45 of the 90, then 10 of those (0, 8, ..., 72 of the 45 -> 0, ..., 144/2).
  mix = {source(dir / "virtual", LabelEncoding::kSemfuse, 2)};
  mix[0].scans = 10;
  const ScanDataset every2 = ScanDataset::load(mix, space);
  ASSERT_EQ(every2.size(), 10u);
  EXPECT_NE(every2[9].name.find("000080.bin"), std::string::npos);  // item 40 of the 45: scan 80
  // A repeated source: its scans drawn `repeat` times an epoch, and weighed so in the class
  // shares the class weights come from; the scans are held once.
  mix = {source(dir / "source"), source(dir / "pseudo")};
  mix[0].scans = 6;
  mix[1].repeat = 4;
  const ScanDataset weighted = ScanDataset::load(mix, space);
  ASSERT_EQ(weighted.size(), 12u);
  const std::vector<std::size_t> draws = weighted.draws();
  ASSERT_EQ(draws.size(), 6u + 4u * 6u);
  EXPECT_EQ(std::count(draws.begin(), draws.end(), 0u), 1);
  EXPECT_EQ(std::count(draws.begin(), draws.end(), 11u), 4);
  const auto shares = weighted.classFrequencies();
  EXPECT_DOUBLE_EQ(shares[0], 0.2);   // road: 6 of 30 draws
  EXPECT_DOUBLE_EQ(shares[11], 0.8);  // car: 24 of 30
  mix[1].repeat = 0;
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load(mix, space), "repeat must be positive");
  EXPECT_EQ(evenlySpaced(5, 0), (std::vector<std::size_t>{0, 1, 2, 3, 4}));
  EXPECT_EQ(evenlySpaced(10, 4), (std::vector<std::size_t>{0, 2, 5, 7}));
}

TEST(Datasets, BadDataIsNamed) {
  test::TempDir dir;
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load({source(dir / "none")}, space), "expected the SemanticKITTI layout");
  writeTinyKitti(dir / "big", {1, 2, 99});
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load({source(dir / "big")}, space), "000000.label: entry 2: semantic id 99");
  writeTinyKitti(dir / "cut", {1, 2, 3});
  test::truncateFile(dir / "cut" / "sequences" / "00" / "labels" / "000001.label", 8);
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load({source(dir / "cut")}, space), "000001.label");
  writeTinyKitti(dir / "missing", {1, 2, 3});
  fs::remove(dir / "missing" / "sequences" / "00" / "labels" / "000000.label");
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load({source(dir / "missing")}, space), "has no label file");
  writeTinyKitti(dir / "unknown", {40, 10, 7777});
  SEMFUSE_EXPECT_THROW_WITH(ScanDataset::load({source(dir / "unknown", LabelEncoding::kSemanticKitti)}, space),
                            "SemanticKITTI id 7777");
}

TEST(Augmentation, KeepsFieldsAlignedAndPreservesGeometry) {
  core::PointCloud c = line(1000);
  for (std::size_t i = 0; i < c.size(); ++i) c.labels.push_back(static_cast<core::ClassId>(i % 7));
  std::mt19937_64 rng(3);
  AugmentConfig rot_only = AugmentConfig::none();
  rot_only.rotation_deg = 180;
  const core::PointCloud r = augment(c, rot_only, rng);
  ASSERT_EQ(r.size(), c.size());
  for (std::size_t i = 0; i < c.size(); ++i) {
    EXPECT_NEAR(r.positions[i].norm(), c.positions[i].norm(), 1e-6 * c.positions[i].norm());  // a rotation about z
    EXPECT_FLOAT_EQ(r.positions[i].z(), c.positions[i].z());
    EXPECT_EQ(r.labels[i], c.labels[i]);
  }
  AugmentConfig drop = AugmentConfig::none();
  drop.dropout_max = 0.5;
  std::size_t fewer = 0;
  for (int k = 0; k < 20; ++k) {
    const core::PointCloud d = augment(c, drop, rng);
    fewer += d.size() < c.size();
    ASSERT_EQ(d.labels.size(), d.size());
    ASSERT_EQ(d.intensity.size(), d.size());
    EXPECT_GE(d.size(), 400u);
    for (std::size_t i = 0; i < d.size(); ++i) {
      // Intensity i belongs to label i % 7: dropping keeps the pairs.
      EXPECT_EQ(d.labels[i], static_cast<core::ClassId>(static_cast<std::size_t>(d.intensity[i]) % 7));
    }
  }
  EXPECT_GT(fewer, 15u);
  // Tilt keeps the range and moves z; the intensity gain scales every intensity by one factor.
  AugmentConfig tilt = AugmentConfig::none();
  tilt.tilt_deg = 5;
  tilt.intensity_gain = 0.5;
  const core::PointCloud t = augment(c, tilt, rng);
  ASSERT_EQ(t.size(), c.size());
  double max_dz = 0;
  const float gain = t.intensity[1] / c.intensity[1];
  EXPECT_GE(gain, 0.5f);
  EXPECT_LE(gain, 1.5f);
  for (std::size_t i = 0; i < c.size(); ++i) {
    EXPECT_NEAR(t.positions[i].norm(), c.positions[i].norm(), 1e-5 * c.positions[i].norm() + 1e-6);
    max_dz = std::max(max_dz, static_cast<double>(std::abs(t.positions[i].z() - c.positions[i].z())));
    EXPECT_NEAR(t.intensity[i], gain * c.intensity[i], 1e-4f * (1 + c.intensity[i]));
  }
  EXPECT_GT(max_dz, 1e-3);
  // A missing field drops from whole scans, at about its probability; the geometry stays.
  for (std::size_t i = 0; i < c.size(); ++i) c.ring.at(i) = static_cast<std::uint16_t>(i % 64);
  AugmentConfig missing = AugmentConfig::none();
  missing.missing_intensity_probability = 0.5;
  missing.missing_rings_probability = 0.25;
  std::size_t no_intensity = 0, no_rings = 0;
  for (int k = 0; k < 200; ++k) {
    const core::PointCloud m = augment(c, missing, rng);
    ASSERT_EQ(m.size(), c.size());
    EXPECT_EQ(m.positions[5], c.positions[5]);
    const bool zero = std::all_of(m.intensity.begin(), m.intensity.end(), [](float v) { return v == 0.0f; });
    EXPECT_TRUE(zero || m.intensity == c.intensity);
    no_intensity += zero;
    no_rings += !m.hasRings();
    EXPECT_TRUE(!m.hasRings() || m.ring == c.ring);
  }
  EXPECT_GT(no_intensity, 70u);
  EXPECT_LT(no_intensity, 130u);
  EXPECT_GT(no_rings, 25u);
  EXPECT_LT(no_rings, 75u);
  AugmentConfig bad;
  bad.missing_rings_probability = 1.5;
  SEMFUSE_EXPECT_THROW_WITH(bad.validate(), "AugmentConfig.missing_rings_probability");
  bad = AugmentConfig();
  bad.scale = 1.5;
  SEMFUSE_EXPECT_THROW_WITH(bad.validate(), "AugmentConfig.scale");
  bad = AugmentConfig();
  bad.tilt_deg = 45;
  SEMFUSE_EXPECT_THROW_WITH(bad.validate(), "AugmentConfig.tilt_deg");
}

TEST(Datasets, LabelImageHoldsTheWinningPointsClass) {
  perception::RangeInputConfig cfg;
  cfg.projection.width = 64;
  cfg.projection.height = 16;
  cfg.projection.fov_up_rad = 0.4;
  cfg.projection.fov_down_rad = 0.4;
  const perception::RangeImagePipeline pipeline(cfg);
  core::PointCloud c;
  c.push_back({5, 0, 0}, 0, 0, 0);  // far, loses the pixel
  c.push_back({2, 0, 0}, 0, 0, 0);  // near, wins
  c.push_back({2, 0, 0}, 0, 0, 0);  // unlabelled twin: ties go to the first
  c.labels = {1, 2, core::kUnknownClass};
  const TrainingSample s = makeSample(c, pipeline);
  const auto& px = s.input.image.point_pixel[1];
  EXPECT_EQ(s.labels[static_cast<std::size_t>(px.v * 64 + px.u)], 2);
  std::size_t labelled = 0;
  for (auto l : s.labels) labelled += l >= 0;
  EXPECT_EQ(labelled, 1u);
}

TEST(TrainConfigYaml, ReadsARunAndNamesBadKeys) {
  test::TempDir dir;
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  test::writeBytes(dir / "ok.yaml", R"(
model: {width: 0.5, channels: [range, x, y, z]}
input:
  projection: {width: 512, height: 64, fov_up_deg: 2.0, fov_down_deg: 24.9}
  norm: auto
train: [{root: data/source, sequences: ["00"], every: 2}, {root: data/pseudo, repeat: 25}]
epochs: 3
augment: {rotation_deg: 90}
)");
  const TrainSetup s = loadTrainSetup(dir / "ok.yaml", space);
  EXPECT_EQ(s.train.model.net.width, 0.5);
  EXPECT_EQ(s.train.model.net.in_channels, 4);
  EXPECT_EQ(s.train.model.net.classes, 15);
  EXPECT_NEAR(s.train.model.input.projection.fov_down_rad, 24.9 * M_PI / 180, 1e-12);
  EXPECT_TRUE(s.norm_from_training_set);
  ASSERT_EQ(s.train_data.size(), 2u);
  EXPECT_EQ(s.train_data[0].every, 2u);
  EXPECT_EQ(s.train_data[0].repeat, 1u);
  EXPECT_EQ(s.train_data[1].repeat, 25u);
  EXPECT_EQ(s.train.epochs, 3);
  EXPECT_EQ(s.train.augment.rotation_deg, 90);

  test::writeBytes(dir / "typo.yaml", "train: [{root: x}]\naugment: {rotaton_deg: 90}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "typo.yaml", space), "'augment.rotaton_deg': not a setting here");
  test::writeBytes(dir / "norepeat.yaml", "train: [{root: x, repeat: 0}]\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "norepeat.yaml", space), "'train[0].repeat': must be positive");
  test::writeBytes(dir / "notrain.yaml", "epochs: 3\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "notrain.yaml", space), "'train': required");
  test::writeBytes(dir / "badval.yaml", "train: [{root: x}]\nbatch_size: 32\naccumulate: 4\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "badval.yaml", space), "at most 64");
  test::writeBytes(dir / "badtype.yaml", "train: [{root: x}]\nepochs: many\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "badtype.yaml", space), "'epochs'");
  test::writeBytes(dir / "rows.yaml", "train: [{root: x}]\ninput: {rows: ring, intensity: rank, projection: {width: 64, "
                                      "beam_elevations_deg: [2, 0, -3, -4, -5, -6, -7, -8, -9, -10, -11, -12, -13, -14, -15, -16]}}\naugment: {tilt_deg: 2, intensity_gain: 0.3}\n");
  const TrainSetup rows = loadTrainSetup(dir / "rows.yaml", space);
  EXPECT_TRUE(rows.train.model.input.rows_from_rings);
  EXPECT_EQ(rows.train.model.input.intensity, perception::IntensityInput::kRank);
  EXPECT_EQ(rows.train.model.input.projection.height, 16);
  EXPECT_EQ(rows.train.model.input.projection.width, 64);
  EXPECT_NEAR(rows.train.model.input.projection.fov_down_rad, 16 * M_PI / 180, 1e-12);
  EXPECT_NEAR(rows.train.model.input.projection.beam_elevations_rad[1], 0.0, 1e-12);
  test::writeBytes(dir / "badint.yaml", "train: [{root: x}]\ninput: {intensity: log}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "badint.yaml", space), "'input.intensity': intensity 'log'");
  EXPECT_EQ(rows.train.augment.tilt_deg, 2);
  EXPECT_EQ(rows.train.augment.intensity_gain, 0.3);
  test::writeBytes(dir / "badrows.yaml", "train: [{root: x}]\ninput: {rows: beams}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "badrows.yaml", space), "'input.rows': rows 'beams': must be ring or elevation");
  test::writeBytes(dir / "badchan.yaml", "train: [{root: x}]\nmodel: {channels: [range, colour]}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadTrainSetup(dir / "badchan.yaml", space), "'colour' is not one of");
}

TEST(TrainConfigYaml, AugmentJsonReadsBackAsTheSameAugmentation) {
  test::TempDir dir;
  AugmentConfig a;
  a.rotation_deg = 90;
  a.flip_probability = 0.25;
  a.translate_xy_m = 2;
  a.translate_z_m = 0.3;
  a.scale = 0.15;
  a.dropout_max = 0.2;
  a.tilt_deg = 1.5;
  a.intensity_gain = 0.1;
  a.missing_intensity_probability = 0.2;
  a.missing_rings_probability = 1.0 / 3;  // not a short decimal: the text keeps every bit
  // JSON is YAML: the writer's output is an `augment:` map the training config reads.
  test::writeBytes(dir / "a.yaml", "train: [{root: x}]\naugment: " + augmentJson(a) + "\n");
  const AugmentConfig b = loadTrainSetup(dir / "a.yaml", core::LabelSpace::semfuse15()).train.augment;
  EXPECT_EQ(b.rotation_deg, a.rotation_deg);
  EXPECT_EQ(b.flip_probability, a.flip_probability);
  EXPECT_EQ(b.translate_xy_m, a.translate_xy_m);
  EXPECT_EQ(b.translate_z_m, a.translate_z_m);
  EXPECT_EQ(b.scale, a.scale);
  EXPECT_EQ(b.dropout_max, a.dropout_max);
  EXPECT_EQ(b.tilt_deg, a.tilt_deg);
  EXPECT_EQ(b.intensity_gain, a.intensity_gain);
  EXPECT_EQ(b.missing_intensity_probability, a.missing_intensity_probability);
  EXPECT_EQ(b.missing_rings_probability, a.missing_rings_probability);
  EXPECT_EQ(augmentJson(b), augmentJson(a));
}

TEST(TrainConfigYaml, NormFilesRoundTripAndAdaptOnlyTheNamedChannels) {
  test::TempDir dir;
  perception::RangeInputConfig cfg;
  cfg.norm = {{1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}};
  const std::vector<perception::ChannelNorm> target = {{10, 1}, {20, 2}, {30, 3}, {40, 4}, {50, 5}};
  test::writeBytes(dir / "n.yaml", perception::normYaml(cfg.channels, target, "test"));
  const auto read = perception::readNormYaml(dir / "n.yaml");
  ASSERT_EQ(read.size(), 5u);
  const auto adapted = perception::adaptNorm(cfg, read, {perception::LidarChannel::kZ, perception::LidarChannel::kIntensity});
  EXPECT_EQ(adapted[0].mean, 1);   // range kept
  EXPECT_EQ(adapted[3].mean, 40);  // z adapted
  EXPECT_EQ(adapted[4].mean, 50);  // intensity adapted
  test::writeBytes(dir / "bad.yaml", "channels:\n  - {name: z, mean: 1, std: -2}\n");
  SEMFUSE_EXPECT_THROW_WITH(perception::readNormYaml(dir / "bad.yaml"), "bad.yaml: channels[0]");
}

}  // namespace
}  // namespace semfuse::learning
