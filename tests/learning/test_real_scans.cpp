// The committed LiDAR models on the real scans in ../shared/data: the source-domain model
// (simulated drives as the presets make them) and the model for real scans (simulated
// drives made to transfer: docs/lidar.md, "Real scans"), on the SemanticKITTI scans (a real
// HDL-64E, the sensor the simulated source domain imitates) and the Ouster frames.
// Behaviour is asserted (every point gets a distribution, the projected ones from the
// network); the source model's accuracy is printed and recorded, the real-scan models' have
// floors a little under what docs/lidar.md measures, as has the network fine-tuned on the
// real KITTI frames' camera pseudo-labels. No model has seen a real LiDAR label.
#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/core/label_space.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "semfuse/learning/dataset.hpp"
#include "semfuse/learning/trainer.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::perception {
namespace {

const std::filesystem::path kModel = std::filesystem::path(SEMFUSE_MODELS_DIR) / "lidar" / "source_hdl64" / "best.pt";
// Measured 9.6 % (seq 04, 6 scans) and 10.0 % (seq 01, 1 scan): docs/lidar.md.
constexpr double kSeq04Floor = 0.08, kSeq01Floor = 0.085;
const std::filesystem::path kRealModel = std::filesystem::path(SEMFUSE_MODELS_DIR) / "lidar" / "source_hdl64_real" / "best.pt";
// The same recipe on drives with the simulator's realism: measured 12.8 % and 13.8 %.
const std::filesystem::path kRealismModel = std::filesystem::path(SEMFUSE_MODELS_DIR) / "lidar" / "source_hdl64_realism" / "best.pt";
constexpr double kRealismSeq04Floor = 0.115, kRealismSeq01Floor = 0.125;
// That one fine-tuned on camera-only pseudo-labels of the four real KITTI object frames beside
// its drives (label propagation on real data, segment's default): measured 14.9 % and 13.8 %.
const std::filesystem::path kLabelpropModel = std::filesystem::path(SEMFUSE_MODELS_DIR) / "lidar" / "real_labelprop_hdl64" / "best.pt";
constexpr double kLabelpropSeq04Floor = 0.135, kLabelpropSeq01Floor = 0.125;

void expectDistributions(const core::PointCloud& c) {
  ASSERT_EQ(c.numClasses(), 15u);
  for (std::size_t i = 0; i < c.size(); i += 97) {
    double sum = 0;
    for (std::size_t k = 0; k < 15; ++k) sum += std::exp(static_cast<double>(c.logProbs(i)[k]));
    ASSERT_NEAR(sum, 1.0, 1e-4) << "point " << i;
  }
}

TEST(RealScans, SourceModelOnSemanticKittiAndOuster) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  ASSERT_TRUE(std::filesystem::exists(kModel)) << kModel << " is committed with the repository";
  const core::LabelSpace space = core::LabelSpace::semfuse15();

  auto seg = LidarSegmenter::load(kModel);
  core::PointCloud kitti = io::readKittiBin(data / "semantickitti_seq01" / "velodyne" / "000000.bin");
  const auto& mapping = space.mapping("semantickitti");
  for (const auto& l : io::readKittiLabels(data / "semantickitti_seq01" / "labels" / "000000.label", kitti.size())) {
    kitti.labels.push_back(mapping.map(l.semantic));
  }
  const RangeInput in = seg.pipeline().prepare(kitti);
  const std::size_t without = seg.pipeline().backProject(in, seg.forward(in), 15, kitti);
  EXPECT_LT(without, kitti.size() / 50);  // the model's HDL-64E FoV covers the real one
  expectDistributions(kitti);
  eval::ConfusionMatrix cm(15);  // as semfuse segment counts: points without a pixel are misses
  const auto pred = kitti.argmaxLabels();
  for (std::size_t i = 0; i < kitti.size(); ++i) {
    cm.add(kitti.labels[i], in.image.point_pixel[i].u < 0 ? core::kUnknownClass : pred[i]);
  }
  std::printf("real SemanticKITTI scan (seq 01, scan 0): point-wise mIoU %.1f %%, accuracy %.1f %%\n", 100 * cm.meanIou(),
              100 * cm.accuracy());
  RecordProperty("semantickitti_miou_percent", static_cast<int>(std::lround(100 * cm.meanIou())));

  const auto dir = data / "ouster_os0_128";
  const auto meta = io::OusterMetadata::read(dir / "OS-0-128-U1_v2.3.0_1024x10.json");
  core::PointCloud os0 = io::ousterToCloud(io::readOusterPcap(dir / "OS-0-128-U1_v2.3.0_1024x10.pcap", meta).at(0), meta);
  seg.setInput(seg.config().input.forSensor(meta.projectionConfig()));
  EXPECT_EQ(seg.pipeline().height(), 64);  // 128 beams subsampled to the network's 64 rows
  EXPECT_EQ(seg.pipeline().width(), 512);
  const LidarSegmentStats so = seg.segment(os0);
  EXPECT_EQ(so.without_pixel, 0u);
  expectDistributions(os0);
}

TEST(RealScans, RealScanModelsOnSemanticKittiAboveTheirFloors) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  struct Case {
    std::filesystem::path model;
    const char* folder;
    double floor;
  };
  for (const Case& c : {Case{kRealModel, "semantickitti_seq04", kSeq04Floor}, Case{kRealModel, "semantickitti_seq01", kSeq01Floor},
                        Case{kRealismModel, "semantickitti_seq04", kRealismSeq04Floor},
                        Case{kRealismModel, "semantickitti_seq01", kRealismSeq01Floor},
                        Case{kLabelpropModel, "semantickitti_seq04", kLabelpropSeq04Floor},
                        Case{kLabelpropModel, "semantickitti_seq01", kLabelpropSeq01Floor}}) {
    ASSERT_TRUE(std::filesystem::exists(c.model)) << c.model << " is committed with the repository";
    const auto seg = LidarSegmenter::load(c.model);
    ASSERT_TRUE(seg.config().input.rows_from_rings);
    ASSERT_EQ(seg.config().input.intensity, perception::IntensityInput::kRank);
    learning::DatasetSource src;
    src.root = data / c.folder;
    src.encoding = learning::LabelEncoding::kSemanticKitti;
    const learning::ScanDataset set = learning::ScanDataset::load({src}, space);
    const eval::ConfusionMatrix cm = learning::evaluateSegmenter(seg, set);
    std::printf("%s on %s (%zu scans): point-wise mIoU %.1f %% (floor %.1f %%)\n", c.model.parent_path().filename().c_str(), c.folder,
                set.size(), 100 * cm.meanIou(), 100 * c.floor);
    EXPECT_GE(cm.meanIou(), c.floor) << c.model << " on " << c.folder;
  }
  // Sequence 04's file gives its beams; sequence 01's does not (rows by elevation).
  EXPECT_TRUE(io::readKittiBin(data / "semantickitti_seq04" / "velodyne" / "000000.bin").hasRings());
  // The Ouster frames (128 beams to the network's 64 rows by beam, reflectivity ranked):
  // every point gets a distribution.
  for (const auto& [dir, name] : {std::pair{"ouster_os0_128", "OS-0-128-U1_v2.3.0_1024x10"}, std::pair{"ouster_more", "OS-2-128-U1_v2.3.0_1024x10"}}) {
    const auto meta = io::OusterMetadata::read(data / dir / (std::string(name) + ".json"));
    core::PointCloud cloud = io::ousterToCloud(io::readOusterPcap(data / dir / (std::string(name) + ".pcap"), meta).at(0), meta);
    LidarSegmenter s = LidarSegmenter::load(kLabelpropModel);
    s.setInput(s.config().input.forSensor(meta.projectionConfig()));
    EXPECT_EQ(s.pipeline().height(), 64) << name;
    const LidarSegmentStats st = s.segment(cloud);
    EXPECT_EQ(st.without_pixel, 0u) << name;
    expectDistributions(cloud);
  }
}

}  // namespace
}  // namespace semfuse::perception
