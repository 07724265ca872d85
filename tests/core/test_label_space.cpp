#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>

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

// The official class lists, written out here as an independent reference: Cityscapes' 19
// train classes with ENet's "Unlabeled" first, COCO's 80 detector classes (coco.names), and
// SemanticKITTI's 34 raw ids (semantic-kitti.yaml, "labels:").
const std::vector<std::string> kCityscapesEnet = {
    "Unlabeled", "Road", "Sidewalk", "Building", "Wall", "Fence", "Pole", "TrafficLight", "TrafficSign", "Vegetation",
    "Terrain", "Sky", "Person", "Rider", "Car", "Truck", "Bus", "Train", "Motorcycle", "Bicycle"};
const std::vector<std::string> kCoco = {
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat", "traffic light", "fire hydrant",
    "stop sign", "parking meter", "bench", "bird", "cat", "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra",
    "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee", "skis", "snowboard", "sports ball", "kite",
    "baseball bat", "baseball glove", "skateboard", "surfboard", "tennis racket", "bottle", "wine glass", "cup", "fork",
    "knife", "spoon", "bowl", "banana", "apple", "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut",
    "cake", "chair", "couch", "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote",
    "keyboard", "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase", "scissors",
    "teddy bear", "hair drier", "toothbrush"};
const std::vector<std::pair<std::uint32_t, std::string>> kSemanticKitti = {
    {0, "unlabeled"}, {1, "outlier"}, {10, "car"}, {11, "bicycle"}, {13, "bus"}, {15, "motorcycle"}, {16, "on-rails"},
    {18, "truck"}, {20, "other-vehicle"}, {30, "person"}, {31, "bicyclist"}, {32, "motorcyclist"}, {40, "road"},
    {44, "parking"}, {48, "sidewalk"}, {49, "other-ground"}, {50, "building"}, {51, "fence"}, {52, "other-structure"},
    {60, "lane-marking"}, {70, "vegetation"}, {71, "trunk"}, {72, "terrain"}, {80, "pole"}, {81, "traffic-sign"},
    {99, "other-object"}, {252, "moving-car"}, {253, "moving-bicyclist"}, {254, "moving-person"},
    {255, "moving-motorcyclist"}, {256, "moving-on-rails"}, {257, "moving-bus"}, {258, "moving-truck"},
    {259, "moving-other-vehicle"}};

std::vector<std::string> lines(const std::filesystem::path& path) {
  std::vector<std::string> out;
  std::ifstream in(path);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) out.push_back(l);
  return out;
}

TEST(LabelSpace, MappingTablesAreTheOfficialClassLists) {
  const LabelSpace space = LabelSpace::semfuse15();
  const auto check = [](const LabelMapping& table, const std::vector<std::pair<std::uint32_t, std::string>>& official) {
    ASSERT_EQ(table.entries().size(), official.size()) << table.name();
    for (const auto& [id, name] : official) EXPECT_EQ(table.externalName(id), std::optional<std::string>(name)) << table.name() << " " << id;
  };
  std::vector<std::pair<std::uint32_t, std::string>> cs, coco;
  for (std::uint32_t i = 0; i < kCityscapesEnet.size(); ++i) cs.emplace_back(i, kCityscapesEnet[i]);
  for (std::uint32_t i = 0; i < kCoco.size(); ++i) coco.emplace_back(i, kCoco[i]);
  EXPECT_EQ(cs.size(), 20u);
  EXPECT_EQ(coco.size(), 80u);
  EXPECT_EQ(kSemanticKitti.size(), 34u);
  check(space.mapping("cityscapes"), cs);
  check(space.mapping("coco"), coco);
  check(space.mapping("semantickitti"), kSemanticKitti);
  // Every target is a class of the space or explicitly none; the street classes all map.
  for (const char* name : {"cityscapes", "coco", "semantickitti"})
    for (const auto& e : space.mapping(name).entries()) EXPECT_TRUE(e.target < space.size() || e.target == kUnknownClass) << name;
  for (const char* street : {"person", "bicycle", "car", "motorcycle", "bus", "truck"}) {
    const auto at = std::find(kCoco.begin(), kCoco.end(), street) - kCoco.begin();
    EXPECT_NE(space.mapping("coco").map(static_cast<std::uint32_t>(at)), kUnknownClass) << street;
  }
  // The models' own class files agree, where ../shared has them.
  const auto data = test::sharedDataDir();
  if (!data) SEMFUSE_SKIP_WITHOUT_SHARED(test::sharedDataPath().string());
  const auto models = data->parent_path() / "models";
  // Darknet's coco.names spells six classes its own way; in COCO's order all the same.
  const std::map<std::string, std::string> darknet = {{"motorbike", "motorcycle"}, {"aeroplane", "airplane"}, {"sofa", "couch"},
                                                      {"pottedplant", "potted plant"}, {"diningtable", "dining table"}, {"tvmonitor", "tv"}};
  std::vector<std::string> names = lines(models / "fastestdet" / "coco.names");
  for (auto& n : names)
    if (darknet.count(n)) n = darknet.at(n);
  EXPECT_EQ(names, kCoco);
  EXPECT_EQ(lines(models / "enet_cityscapes" / "enet-classes.txt"), kCityscapesEnet);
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
