#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/core/label_space.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::core {
namespace {

TEST(LabelSpace, Semfuse15HasTheDesignClassesAndFlags) {
  const LabelSpace space = LabelSpace::semfuse15();
  ASSERT_EQ(space.size(), 15u);
  const std::vector<std::string> names = {
      "road", "sidewalk", "building", "barrier", "pole", "traffic-sign", "vegetation", "terrain",
      "sky", "person", "bicycle", "car", "truck", "water", "other-object"};
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(space.info(static_cast<ClassId>(i)).name, names[i]);
  }
  std::vector<std::string> ground, dynamic;
  for (const auto& c : space.classes()) {
    if (c.ground) ground.push_back(c.name);
    if (c.dynamic) dynamic.push_back(c.name);
  }
  EXPECT_EQ(ground, (std::vector<std::string>{"road", "sidewalk", "vegetation", "terrain"}));
  EXPECT_EQ(dynamic, (std::vector<std::string>{"person", "bicycle", "car", "truck"}));
  EXPECT_EQ(space.colorOf(space.id("car")), (Rgb{0, 0, 142}));
  EXPECT_EQ(space.colorOf(kUnknownClass), (Rgb{0, 0, 0}));
  EXPECT_EQ(space.nameOf(kUnknownClass), "unknown");
  EXPECT_THROW(space.id("tree"), std::out_of_range);
  EXPECT_THROW(space.info(15), std::out_of_range);
}

TEST(LabelSpace, MappingTablesCoverTheExternalSpaces) {
  const LabelSpace space = LabelSpace::semfuse15();
  const auto& cs = space.mapping("cityscapes");
  const auto& coco = space.mapping("coco");
  const auto& kitti = space.mapping("semantickitti");
  EXPECT_EQ(cs.entries().size(), 20u);
  EXPECT_EQ(coco.entries().size(), 80u);
  EXPECT_EQ(kitti.entries().size(), 34u);
  // Every table lists consecutive detector outputs with no gaps.
  for (std::uint32_t i = 0; i < 80; ++i) EXPECT_TRUE(coco.contains(i)) << i;
  EXPECT_EQ(cs.map(0), kUnknownClass);
  EXPECT_EQ(cs.map(13), space.id("person"));  // Rider
  EXPECT_EQ(cs.map(16), space.id("truck"));   // Bus
  EXPECT_EQ(coco.map(0), space.id("person"));
  EXPECT_EQ(coco.map(3), space.id("bicycle"));  // motorcycle
  EXPECT_EQ(coco.map(7), space.id("truck"));
  EXPECT_EQ(coco.map(16), kUnknownClass);  // dog
  EXPECT_EQ(kitti.map(40), space.id("road"));
  EXPECT_EQ(kitti.map(44), space.id("road"));  // parking
  EXPECT_EQ(kitti.map(71), space.id("vegetation"));  // trunk
  EXPECT_EQ(kitti.map(254), space.id("person"));  // moving-person
  EXPECT_EQ(kitti.externalName(72), std::optional<std::string>("terrain"));
  EXPECT_FALSE(kitti.tryMap(12345).has_value());
  SEMFUSE_EXPECT_THROW_WITH(kitti.map(12345), "12345");
}

TEST(LabelSpace, BadYamlNamesTheField) {
  const std::string head = "name: t\nclasses:\n  - {name: a, color: [1, 2, 3]}\n";
  SEMFUSE_EXPECT_THROW_WITH(LabelSpace::fromYamlString("name: t\n", "x.yaml"), "classes");
  SEMFUSE_EXPECT_THROW_WITH(
      LabelSpace::fromYamlString("classes:\n  - {name: a, color: [1, 2, 300]}\n", "x.yaml"),
      "classes[0].color");
  SEMFUSE_EXPECT_THROW_WITH(
      LabelSpace::fromYamlString("classes:\n  - {name: a, color: [1, 2]}\n", "x.yaml"),
      "classes[0].color");
  SEMFUSE_EXPECT_THROW_WITH(
      LabelSpace::fromYamlString(head + "  - {name: a, color: [1, 2, 3]}\n", "x.yaml"),
      "classes[1].name");
  SEMFUSE_EXPECT_THROW_WITH(
      LabelSpace::fromYamlString(head + "mappings:\n  m:\n    - [0, x, nope]\n", "x.yaml"),
      "mappings.m[0]");
  SEMFUSE_EXPECT_THROW_WITH(
      LabelSpace::fromYamlString(head + "mappings:\n  m:\n    - [0, x, a]\n    - [0, y, a]\n",
                                 "x.yaml"),
      "listed twice");
  SEMFUSE_EXPECT_THROW_WITH(LabelSpace::fromYamlString("classes: [a: [", "x.yaml"), "x.yaml");
  SEMFUSE_EXPECT_THROW_WITH(LabelSpace::fromYaml("/nonexistent/labels.yaml"), "/nonexistent");
}

}  // namespace
}  // namespace semfuse::core
