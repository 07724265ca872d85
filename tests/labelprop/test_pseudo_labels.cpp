// Pseudo-labels from a semantic map and the ground reset (paper Sec. 3.5).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "semfuse/core/log_prob.hpp"
#include "semfuse/labelprop/pseudo_labels.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::labelprop {
namespace {

const core::LabelSpace& space() {
  static const core::LabelSpace s = core::LabelSpace::semfuse15();
  return s;
}

/// Log-probabilities: `p` for class c, the rest spread evenly.
void setDistribution(float* lp, std::size_t C, core::ClassId c, float p) {
  for (std::size_t k = 0; k < C; ++k) lp[k] = std::log(k == c ? p : (1 - p) / static_cast<float>(C - 1));
}

TEST(PseudoLabels, AreTheMapsArgmaxWhereConfidentAndUnknownElsewhere) {
  const std::size_t C = space().size();
  mapping::SemanticMapConfig mc;
  mc.voxel_size_m = 0.5;
  mc.horizon_scans = 0;  // the flight's infinite-horizon map
  mapping::SemanticMap map(mc, C);
  // 2000 random points in a 10 m cube, each with a random class and confidence.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> pos(0, 10), conf(0.3f, 0.99f);
  std::uniform_int_distribution<int> cls(0, static_cast<int>(C) - 1);
  core::PointCloud cloud;
  for (int i = 0; i < 2000; ++i) cloud.push_back({pos(rng), pos(rng), pos(rng)}, 0, 0, 0);
  cloud.initLogProbs(C);
  for (std::size_t i = 0; i < cloud.size(); ++i) setDistribution(cloud.logProbs(i), C, static_cast<core::ClassId>(cls(rng)), conf(rng));
  map.integrate(cloud, geometry::SE3());
  // Queries: the same points and as many others, partly outside the observed cube.
  core::PointCloud query;
  std::uniform_real_distribution<float> wide(-5, 15);
  for (int i = 0; i < 4000; ++i) query.push_back(i < 2000 ? cloud.positions[i] : Eigen::Vector3f(wide(rng), wide(rng), wide(rng)), 0, 0, 0);
  query.push_back({std::nanf(""), 0, 0}, 0, 0, 0);
  PseudoLabelStats st;
  const auto labels = pseudoLabelsFromMap(map, query, 0.8, mapping::Horizon::kInfinite, &st);
  ASSERT_EQ(labels.size(), query.size());
  std::size_t confident = 0, low = 0, none = 0;
  for (std::size_t i = 0; i < query.size(); ++i) {
    const auto v = query.positions[i].allFinite() ? map.at(query.positions[i].cast<double>(), mapping::Horizon::kInfinite) : std::nullopt;
    if (!v) {
      EXPECT_EQ(labels[i], core::kUnknownClass) << i;
      ++none;
    } else if (v->confidence >= 0.8f) {
      EXPECT_EQ(labels[i], v->label) << i;
      ++confident;
    } else {
      EXPECT_EQ(labels[i], core::kUnknownClass) << i;
      ++low;
    }
  }
  EXPECT_GT(confident, 100u);
  EXPECT_GT(low, 100u);
  EXPECT_GT(none, 100u);
  EXPECT_EQ(st.labelled, confident);
  EXPECT_EQ(st.low_confidence, low);
  EXPECT_EQ(st.no_voxel, none);
  EXPECT_EQ(st.points, query.size());
}

TEST(PseudoLabels, OneVoxelByHand) {
  const std::size_t C = space().size();
  mapping::SemanticMapConfig mc;
  mc.horizon_scans = 0;
  mapping::SemanticMap map(mc, C);
  core::PointCloud cloud;
  cloud.push_back({0.1f, 0.1f, 0.1f}, 0, 0, 0);  // voxel (0, 0, 0): building at 0.9
  cloud.push_back({1.1f, 0.1f, 0.1f}, 0, 0, 0);  // voxel (4, 0, 0): car at 0.7
  cloud.initLogProbs(C);
  setDistribution(cloud.logProbs(0), C, space().id("building"), 0.9f);
  setDistribution(cloud.logProbs(1), C, space().id("car"), 0.7f);
  map.integrate(cloud, geometry::SE3());
  core::PointCloud q;
  q.push_back({0.2f, 0.05f, 0.2f}, 0, 0, 0);
  q.push_back({1.2f, 0.2f, 0.1f}, 0, 0, 0);
  q.push_back({5.0f, 5.0f, 5.0f}, 0, 0, 0);
  EXPECT_EQ(pseudoLabelsFromMap(map, q, 0.8, mapping::Horizon::kInfinite),
            (std::vector<core::ClassId>{space().id("building"), core::kUnknownClass, core::kUnknownClass}));
  EXPECT_EQ(pseudoLabelsFromMap(map, q, 0.6, mapping::Horizon::kInfinite),
            (std::vector<core::ClassId>{space().id("building"), space().id("car"), core::kUnknownClass}));
  // The single-scan variant reads the points' own distributions.
  const std::vector<bool> mask = {true, false};
  EXPECT_EQ(pseudoLabelsFromCloud(cloud, 0.8), (std::vector<core::ClassId>{space().id("building"), core::kUnknownClass}));
  EXPECT_EQ(pseudoLabelsFromCloud(cloud, 0.6, &mask), (std::vector<core::ClassId>{space().id("building"), core::kUnknownClass}));
  SEMFUSE_EXPECT_THROW_WITH(pseudoLabelsFromMap(map, q, 1.5), "min_confidence");
}

/// A 24 m x 24 m ground plane tilted 10 degrees about y, with 2 cm noise, labelled road;
/// a 3 m x 3 m x 4 m building standing on it (walls from 0.3 m above the ground, a roof);
/// and a strip of ground points next to the building that the camera labelled building (the
/// bleed the reset is for).
struct TiltedScene {
  core::PointCloud cloud;
  std::vector<core::ClassId> labels;
  std::vector<int> kind;  // 0 ground road, 1 ground bleed, 2 wall, 3 roof
  static float ground(float x) { return std::tan(10.0f * static_cast<float>(M_PI) / 180.0f) * x; }
  TiltedScene() {
    std::mt19937 rng(5);
    std::normal_distribution<float> noise(0, 0.02f);
    const core::ClassId road = space().id("road"), building = space().id("building");
    const auto add = [&](float x, float y, float z, core::ClassId l, int k) {
      cloud.push_back({x, y, z}, 0, 0, 0);
      labels.push_back(l);
      kind.push_back(k);
    };
    const float bx0 = 4, bx1 = 7, by0 = 4, by1 = 7;  // the building's footprint
    for (float x = -12; x < 12; x += 0.2f) {
      for (float y = -12; y < 12; y += 0.2f) {
        if (x > bx0 && x < bx1 && y > by0 && y < by1) continue;  // under the building
        const bool bleed = x > bx0 - 0.8f && x < bx1 + 0.8f && y > by0 - 0.8f && y < by1 + 0.8f;
        add(x, y, ground(x) + noise(rng), bleed ? building : road, bleed ? 1 : 0);
      }
    }
    for (float h = 0.3f; h <= 4.0f; h += 0.1f) {
      for (float s = 0; s <= 3.0f; s += 0.1f) {
        add(bx0, by0 + s, ground(bx0) + h, building, 2);
        add(bx1, by0 + s, ground(bx1) + h, building, 2);
        add(bx0 + s, by0, ground(bx0 + s) + h, building, 2);
        add(bx0 + s, by1, ground(bx0 + s) + h, building, 2);
      }
    }
    for (float x = bx0; x <= bx1; x += 0.2f)
      for (float y = by0; y <= by1; y += 0.2f) add(x, y, ground(bx1) + 4.0f, building, 3);
  }
};

TEST(GroundReset, ClearsNonGroundLabelsOnATiltedGroundPlaneAndKeepsTheObjects) {
  const TiltedScene scene;
  std::vector<core::ClassId> labels = scene.labels;
  GroundResetConfig cfg;
  const GroundResetStats st = groundReset(scene.cloud, labels, space(), cfg);
  std::size_t bleed = 0, bleed_reset = 0, road_kept = 0, road = 0, object_kept = 0, objects = 0;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    switch (scene.kind[i]) {
      case 0:
        ++road;
        road_kept += labels[i] == scene.labels[i];
        break;
      case 1:
        ++bleed;
        bleed_reset += labels[i] == core::kUnknownClass;
        break;
      default:
        ++objects;
        object_kept += labels[i] == scene.labels[i];
    }
  }
  std::printf("ground reset: %zu of %zu cells fitted, %zu ground points, %zu bled points reset of %zu, %zu of %zu object points kept\n",
              st.cells_fitted, st.cells, st.ground_points, bleed_reset, bleed, object_kept, objects);
  EXPECT_EQ(road_kept, road);  // ground classes are never reset
  EXPECT_GE(bleed_reset, bleed * 99 / 100);  // 2 cm noise against a 15 cm band: all but outliers
  EXPECT_EQ(object_kept, objects);  // walls from 0.3 m up and the roof are off the plane
  EXPECT_EQ(st.reset, bleed_reset);
  EXPECT_EQ(st.cells, 16u);  // [-12, 12) m in 8 m cells: floor(x / 8) from -2 to 1, on both axes
  EXPECT_EQ(st.cells_fitted, 16u);
  // Deterministic.
  std::vector<core::ClassId> again = scene.labels;
  groundReset(scene.cloud, again, space(), cfg);
  EXPECT_EQ(again, labels);
}

TEST(GroundReset, AVerticalWallAloneIsNotGround) {
  // A cell with nothing but a wall: no plane within the tilt limit, nothing reset.
  core::PointCloud cloud;
  std::vector<core::ClassId> labels;
  for (float z = 0; z < 5; z += 0.1f)
    for (float y = 0; y < 5; y += 0.1f) {
      cloud.push_back({1.0f, y, z}, 0, 0, 0);
      labels.push_back(space().id("building"));
    }
  const auto before = labels;
  const GroundResetStats st = groundReset(cloud, labels, space(), GroundResetConfig{});
  EXPECT_EQ(st.cells_fitted, 0u);
  EXPECT_EQ(labels, before);
  GroundResetConfig bad;
  bad.max_tilt_deg = 95;
  SEMFUSE_EXPECT_THROW_WITH(groundReset(cloud, labels, space(), bad), "max_tilt_deg");
}

}  // namespace
}  // namespace semfuse::labelprop
