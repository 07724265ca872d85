#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "semfuse/perception/range_image_input.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::perception {
namespace {

constexpr std::size_t kC = 4;

RangeInputConfig smallSensor() {
  RangeInputConfig c;
  c.projection.width = 64;
  c.projection.height = 16;
  c.projection.fov_up_rad = 0.4;
  c.projection.fov_down_rad = 0.4;
  return c;
}

/// Logits with a margin for `cls` at every pixel (planar C x H x W).
std::vector<float> spikes(const RangeInput& in, const std::vector<int>& cls_per_pixel) {
  const std::size_t hw = in.mask.size();
  std::vector<float> l(kC * hw, 0.0f);
  for (std::size_t pix = 0; pix < hw; ++pix) l[static_cast<std::size_t>(cls_per_pixel[pix]) * hw + pix] = 6.0f;
  return l;
}

TEST(RangeImage, ProjectionThenBackProjectionIsTheIdentityOnUnoccludedPoints) {
  const RangeImagePipeline pipeline(smallSensor());
  const geometry::SphericalProjection proj(smallSensor().networkProjection());
  core::PointCloud cloud;
  for (int v = 0; v < 16; v += 3)
    for (int u = 0; u < 64; u += 5) {
      cloud.push_back(proj.unproject(u, v, 5.0f + 0.1f * u), 0.0f, static_cast<float>(u + v), static_cast<std::uint16_t>(v));
      cloud.labels.push_back(static_cast<core::ClassId>((u + v) % kC));
    }
  const RangeInput in = pipeline.prepare(cloud);
  ASSERT_EQ(in.width, 64);
  ASSERT_EQ(in.height, 16);
  ASSERT_EQ(in.channels, 5);
  EXPECT_EQ(in.image.num_occluded, 0u);
  const std::size_t hw = in.mask.size();
  std::vector<int> cls(hw, 0);
  for (std::size_t pix = 0; pix < hw; ++pix) {
    if (in.image.index[pix] >= 0) cls[pix] = cloud.labels[static_cast<std::size_t>(in.image.index[pix])];
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {  // the channels carry the point's values
    const auto px = in.image.point_pixel[i];
    const std::size_t pix = static_cast<std::size_t>(px.v) * 64 + px.u;
    EXPECT_NEAR(in.data[0 * hw + pix], cloud.positions[i].norm(), 1e-4);
    EXPECT_EQ(in.data[3 * hw + pix], cloud.positions[i].z());
    EXPECT_EQ(in.data[4 * hw + pix], cloud.intensity[i]);
  }
  core::PointCloud out = cloud;
  EXPECT_EQ(pipeline.backProject(in, spikes(in, cls), kC, out), 0u);
  const auto labels = out.argmaxLabels();
  for (std::size_t i = 0; i < cloud.size(); ++i) EXPECT_EQ(labels[i], cloud.labels[i]) << i;
  const float e6 = std::exp(6.0f);
  EXPECT_NEAR(std::exp(out.logProbs(0)[cloud.labels[0]]), e6 / (e6 + 3), 1e-5);  // Eq. (2)
}

TEST(RangeImage, SubsamplingHalvesBothDirectionsAndKeepsEverySecondBeam) {
  RangeInputConfig c;  // OS0-128 at 1024 x 128, with a beam table
  for (int b = 0; b < 128; ++b) c.projection.beam_elevations_rad.push_back(0.78 - b * (1.56 / 127));
  c.subsample = 2;
  const RangeImagePipeline pipeline(c);
  EXPECT_EQ(pipeline.width(), 512);
  EXPECT_EQ(pipeline.height(), 64);
  // A point on beam 3 (odd) lands on the row of its nearest kept beam.
  const double el = c.projection.beam_elevations_rad[3];
  core::PointCloud cloud;
  cloud.push_back(Eigen::Vector3f(static_cast<float>(10 * std::cos(el)), 0, static_cast<float>(10 * std::sin(el))), 0, 0, 3);
  const RangeInput in = pipeline.prepare(cloud);
  const int row = in.image.point_pixel[0].v;
  EXPECT_TRUE(row == 1 || row == 2) << row;  // kept beams 2 and 4 are rows 1 and 2
}

TEST(RangeImage, RowsFromRingsWhenTheCloudKnowsThemElseFromElevations) {
  RangeInputConfig c;
  for (int b = 0; b < 128; ++b) c.projection.beam_elevations_rad.push_back(0.78 - b * (1.56 / 127));
  c.subsample = 2;
  c.rows_from_rings = true;
  const RangeImagePipeline pipeline(c);
  // A point of beam 7 whose elevation is beam 3's (a laser offset): row 7 / 2 by its beam.
  const double el = c.projection.beam_elevations_rad[3];
  core::PointCloud cloud;
  cloud.push_back(Eigen::Vector3f(static_cast<float>(10 * std::cos(el)), 0, static_cast<float>(10 * std::sin(el))), 0, 0, 7);
  RangeInput in = pipeline.prepare(cloud);
  EXPECT_TRUE(in.rows_from_rings);
  EXPECT_EQ(in.image.point_pixel[0].v, 3);
  // Rings all 0 (a file without beams): the elevation's row, and said so.
  cloud.ring[0] = 0;
  in = pipeline.prepare(cloud);
  EXPECT_FALSE(in.rows_from_rings);
  EXPECT_TRUE(in.image.point_pixel[0].v == 1 || in.image.point_pixel[0].v == 2);
  EXPECT_TRUE(parseRowSource("ring"));
  EXPECT_FALSE(parseRowSource("elevation"));
  SEMFUSE_EXPECT_THROW_WITH(parseRowSource("beam"), "rows 'beam': must be ring or elevation");
}

TEST(RangeImage, IntensityRanksAreTheOrderWithinTheScan) {
  const std::vector<float> v = {0.1f, 0.4f, 0.4f, 0.9f, std::nanf("")};
  const auto r = intensityRanks(v);
  EXPECT_NEAR(r[0], 0.125f, 1e-6);  // 4 finite values: 0 below it, itself half
  EXPECT_NEAR(r[1], 0.5f, 1e-6);    // the two ties share their middle
  EXPECT_EQ(r[1], r[2]);
  EXPECT_NEAR(r[3], 0.875f, 1e-6);
  EXPECT_EQ(r[4], 0.0f);
  // Another calibration, gain and unit (255 x + 7): the same ranks.
  std::vector<float> scaled;
  for (const float x : v) scaled.push_back(255 * x + 7);
  EXPECT_EQ(intensityRanks(scaled), r);
  EXPECT_EQ(intensityRanks({3.0f, 3.0f}), (std::vector<float>{0.5f, 0.5f}));
  // Through the pipeline: the channel holds the rank.
  RangeInputConfig c = smallSensor();
  c.channels = {LidarChannel::kIntensity};
  c.intensity = IntensityInput::kRank;
  core::PointCloud cloud;
  cloud.push_back({5, 0, 0}, 0, 40, 0);
  cloud.push_back({0, 5, 0}, 0, 10, 0);
  const RangeInput in = RangeImagePipeline(c).prepare(cloud);
  const auto at = [&](std::size_t i) {
    const auto px = in.image.point_pixel[i];
    return in.data[static_cast<std::size_t>(px.v) * in.width + px.u];
  };
  EXPECT_NEAR(at(0), 0.75f, 1e-6);
  EXPECT_NEAR(at(1), 0.25f, 1e-6);
  EXPECT_EQ(parseIntensityMode("rank"), IntensityInput::kRank);
  EXPECT_EQ(parseIntensityMode("raw"), IntensityInput::kRaw);
  EXPECT_EQ(parseIntensityMode("row-rank"), IntensityInput::kRowRank);
  SEMFUSE_EXPECT_THROW_WITH(parseIntensityMode("log"), "intensity 'log': must be raw, rank or row-rank");
}

TEST(RangeImage, RowRanksAreTheOrderWithinEachRow) {
  // Two rows of four points: the lower row (a nearer, brighter ground, say) ten times the
  // upper one's intensities. Ranked in the scan the rows keep apart; ranked in their row both
  // read the same.
  RangeInputConfig c = smallSensor();
  c.channels = {LidarChannel::kIntensity};
  core::PointCloud cloud;
  const float upper[4] = {1, 3, 2, 4};
  for (int k = 0; k < 4; ++k) {
    const double az = 0.3 * k;
    cloud.push_back({static_cast<float>(5 * std::cos(az)), static_cast<float>(5 * std::sin(az)), 0.0f}, 0, upper[k], 0);
    cloud.push_back({static_cast<float>(5 * std::cos(az)), static_cast<float>(5 * std::sin(az)), -2.0f}, 0, 10 * upper[k], 0);
  }
  const auto channel = [&](IntensityInput mode) {
    c.intensity = mode;
    const RangeInput in = RangeImagePipeline(c).prepare(cloud);
    std::vector<float> v;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const auto px = in.image.point_pixel[i];
      v.push_back(in.data[static_cast<std::size_t>(px.v) * in.width + px.u]);
    }
    return v;
  };
  const auto row = channel(IntensityInput::kRowRank), scan = channel(IntensityInput::kRank);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(row[2 * k], row[2 * k + 1]) << k;  // the same place in its row
    EXPECT_LT(scan[2 * k], scan[2 * k + 1]) << k;
  }
  EXPECT_NEAR(row[0], 0.125f, 1e-6);  // the dimmest of four
  EXPECT_NEAR(row[6], 0.875f, 1e-6);
  // Without intensity in the cloud the channel is 0, as for the other modes.
  cloud.intensity.clear();
  c.intensity = IntensityInput::kRowRank;
  const RangeInput none = RangeImagePipeline(c).prepare(cloud);
  EXPECT_EQ(*std::max_element(none.data.begin(), none.data.end()), 0.0f);
}

TEST(RangeImage, OccludedPointsTakeTheirPixelOrTheirNeighboursInRange) {
  const RangeImagePipeline pipeline(smallSensor());
  const geometry::SphericalProjection proj(smallSensor().networkProjection());
  core::PointCloud cloud;
  cloud.push_back(proj.unproject(20, 8, 2.0f), 0, 0, 8);   // 0: a near occluder (class 1)
  cloud.push_back(proj.unproject(20, 8, 12.0f), 0, 0, 8);  // 1: behind it, same pixel (class 3)
  cloud.push_back(proj.unproject(21, 8, 12.1f), 0, 0, 8);  // 2: the wall next to it (class 3)
  cloud.push_back(proj.unproject(19, 8, 11.9f), 0, 0, 8);  // 3: likewise
  const RangeInput in = pipeline.prepare(cloud);
  EXPECT_EQ(in.image.num_occluded, 1u);
  std::vector<int> cls(in.mask.size(), 0);
  cls[8 * 64 + 20] = 1;
  cls[8 * 64 + 21] = 3;
  cls[8 * 64 + 19] = 3;
  core::PointCloud nearest = cloud, refined = cloud;
  pipeline.backProject(in, spikes(in, cls), kC, nearest);
  EXPECT_EQ(nearest.argmaxLabels()[1], 1);  // the nearest pixel: the occluder's class
  KnnConfig knn;
  knn.enabled = true;
  knn.k = 2;
  pipeline.backProject(in, spikes(in, cls), kC, refined, knn);
  EXPECT_EQ(refined.argmaxLabels()[1], 3);  // its neighbours in range: the wall's
  EXPECT_EQ(refined.argmaxLabels()[0], 1);  // the occluder keeps its own
}

TEST(RangeImage, ChannelStatisticsOfAKnownCloud) {
  const geometry::SphericalProjection proj(smallSensor().networkProjection());
  core::PointCloud cloud;
  for (int u = 0; u < 64; ++u) {
    const Eigen::Vector3f p = proj.unproject(u, u % 2 ? 4 : 11, 8.0f);
    cloud.push_back(p, 0, u % 2 ? 10.0f : 30.0f, 0);
  }
  const auto stats = channelStatistics({cloud}, smallSensor());
  ASSERT_EQ(stats.size(), 5u);
  EXPECT_NEAR(stats[0].mean, 8.0, 1e-4);  // range
  EXPECT_NEAR(stats[4].mean, 20.0, 1e-4);  // intensity: 10 and 30 equally often
  EXPECT_NEAR(stats[4].std, 10.0, 1e-3);
  double z_mean = 0;
  for (const auto& p : cloud.positions) z_mean += p.z() / 64.0;
  EXPECT_NEAR(stats[3].mean, z_mean, 1e-4);
  // Normalised with them, the channels come out standardised.
  RangeInputConfig cfg = smallSensor();
  cfg.norm = stats;
  const RangeInput in = RangeImagePipeline(cfg).prepare(cloud);
  double s = 0;
  std::size_t n = 0;
  for (std::size_t pix = 0; pix < in.mask.size(); ++pix) {
    if (in.mask[pix]) s += in.data[4 * in.mask.size() + pix], ++n;
  }
  EXPECT_NEAR(s / n, 0.0, 1e-5);
}

TEST(RangeImage, BadInputIsNamed) {
  RangeInputConfig c = smallSensor();
  c.norm = {{0, 1}};
  SEMFUSE_EXPECT_THROW_WITH(RangeImagePipeline{c}, "1 entries for 5 channels");
  c = smallSensor();
  c.subsample = 3;
  SEMFUSE_EXPECT_THROW_WITH(RangeImagePipeline{c}, "subsample");
  SEMFUSE_EXPECT_THROW_WITH(parseLidarChannel("reflectivity"), "'reflectivity' is not one of");
  const RangeImagePipeline pipeline(smallSensor());
  core::PointCloud cloud;
  cloud.push_back({5, 0, 0}, 0, 0, 0);
  cloud.push_back({std::nanf(""), 0, 0}, 0, 0, 0);
  const RangeInput in = pipeline.prepare(cloud);
  SEMFUSE_EXPECT_THROW_WITH(pipeline.backProject(in, std::vector<float>(7), kC, cloud), "7 scores for 4 classes");
  EXPECT_EQ(pipeline.backProject(in, std::vector<float>(kC * 64 * 16), kC, cloud), 1u);  // the NaN point: no pixel
  EXPECT_NEAR(std::exp(cloud.logProbs(1)[0]), 0.25, 1e-6);
}

TEST(RangeImage, RealOusterAndSemanticKittiScans) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // The OS0-128 frame with its own beam table, full resolution and subsampled.
  const auto dir = data / "ouster_os0_128";
  const auto meta = io::OusterMetadata::read(dir / "OS-0-128-U1_v2.3.0_1024x10.json");
  const core::PointCloud os0 = io::ousterToCloud(io::readOusterPcap(dir / "OS-0-128-U1_v2.3.0_1024x10.pcap", meta).at(0), meta);
  RangeInputConfig c;
  c.projection = meta.projectionConfig();
  const RangeInput full = RangeImagePipeline(c).prepare(os0);
  EXPECT_EQ(full.width, 1024);
  EXPECT_EQ(full.height, 128);
  EXPECT_EQ(full.image.num_projected, os0.size());  // every return inside the sensor's own FoV
  EXPECT_LT(full.image.num_occluded, os0.size() / 10);  // re-projection collisions stay rare
  c.subsample = 2;
  const RangeInput half = RangeImagePipeline(c).prepare(os0);
  EXPECT_EQ(half.width, 512);
  EXPECT_EQ(half.height, 64);
  // The SemanticKITTI scan: every point goes back to a pixel, z-buffer losers included.
  const core::PointCloud kitti = io::readKittiBin(data / "semantickitti_seq01" / "velodyne" / "000000.bin");
  RangeInputConfig k;
  k.projection.width = 2048;
  k.projection.height = 64;
  k.projection.fov_up_rad = 3.0 * M_PI / 180;
  k.projection.fov_down_rad = 25.0 * M_PI / 180;
  const RangeImagePipeline pipeline(k);
  const RangeInput in = pipeline.prepare(kitti);
  EXPECT_GT(in.image.num_projected, kitti.size() * 99 / 100);
  core::PointCloud out = kitti;
  const std::size_t without = pipeline.backProject(in, std::vector<float>(kC * in.mask.size(), 0.0f), kC, out);
  EXPECT_EQ(without, kitti.size() - in.image.num_projected);
}

}  // namespace
}  // namespace semfuse::perception
