#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/npz.hpp"
#include "semfuse/perception/thermal_agc.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse {
namespace {

TEST(ConfusionMatrix, IouByHand) {
  eval::ConfusionMatrix cm(3);
  cm.add(0, 0, 8);
  cm.add(0, 1, 2);
  cm.add(1, 1, 5);
  cm.add(1, 0, 1);
  cm.add(1, core::kUnknownClass, 4);  // an unlabelled prediction: a miss of class 1
  cm.add(core::kUnknownClass, 1, 9);  // no ground truth: ignored
  EXPECT_NEAR(*cm.iou(0), 8.0 / (10 + 1), 1e-12);
  EXPECT_NEAR(*cm.iou(1), 5.0 / (10 + 2), 1e-12);
  EXPECT_FALSE(cm.iou(2).has_value());  // absent: left out of the mean
  EXPECT_NEAR(cm.meanIou(), 0.5 * (8.0 / 11 + 5.0 / 12), 1e-12);
  EXPECT_EQ(cm.absentClasses(), std::vector<std::size_t>{2});
  EXPECT_EQ(cm.total(), 20u);
}

TEST(ThermalAgc, UsesTheWholeRangeAndKeepsOrder) {
  cv::Mat raw(64, 64, CV_16UC1);
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) raw.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(29000 + 10 * u + (v > 60 ? 800 : 0));
  const cv::Mat out = perception::thermalAgc(raw);
  double lo, hi;
  cv::minMaxLoc(out, &lo, &hi);
  EXPECT_LE(lo, 2);
  EXPECT_GE(hi, 253);
  for (int u = 1; u < 64; ++u) EXPECT_GE(out.at<std::uint8_t>(10, u), out.at<std::uint8_t>(10, u - 1));
  EXPECT_EQ(perception::thermalAgc(cv::Mat(8, 8, CV_16UC1, cv::Scalar(300))).at<std::uint8_t>(0, 0), 128);
  EXPECT_THROW(perception::thermalAgc(cv::Mat(8, 8, CV_8UC1)), std::invalid_argument);
}

TEST(Npz, RoundTripAndCorruptFiles) {
  test::TempDir dir;
  const std::vector<float> f = {1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f};
  const std::vector<std::uint16_t> u = {1, 65535, 7};
  io::writeNpz(dir / "a.npz", {{"f", io::makeNpyArray(f, {2, 3})}, {"u", io::makeNpyArray(u, {3})}});
  const auto back = io::readNpz(dir / "a.npz");
  EXPECT_EQ(back.at("f").shape, (std::vector<std::size_t>{2, 3}));
  EXPECT_EQ(back.at("f").as<float>(), f);
  EXPECT_EQ(back.at("u").as<std::uint16_t>(), u);
  EXPECT_THROW(back.at("u").as<float>(), std::invalid_argument);
  EXPECT_THROW(io::makeNpyArray(f, {4}), std::invalid_argument);
  std::string bytes = io::readTextFile(dir / "a.npz");
  bytes[40] = static_cast<char>(bytes[40] ^ 0x55);  // inside the first array's data
  io::atomicWriteText(dir / "b.npz", bytes);
  EXPECT_THROW(io::readNpz(dir / "b.npz"), core::FileError);
  io::atomicWriteText(dir / "c.npz", bytes.substr(0, bytes.size() / 2));
  SEMFUSE_EXPECT_THROW_WITH(io::readNpz(dir / "c.npz"), "c.npz");
}

TEST(SemanticImage, WritesProbabilitiesLabelsAndPictures) {
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const int w = 8, h = 6;
  core::ProbImage logits(w, h, static_cast<int>(space.size()), core::ScoreKind::kLogits, 0.0f);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) logits.at(u, v)[u < 4 ? 2 : 11] = 3.0f;  // building | car
  test::TempDir dir;
  const auto written = eval::writeSemanticImage(dir / "frame", logits, space, cv::Mat(h, w, CV_8UC3, cv::Scalar(90, 90, 90)));
  ASSERT_EQ(written.size(), 3u);
  for (const auto& p : written) EXPECT_TRUE(std::filesystem::exists(p)) << p;
  const auto npz = io::readNpz(written[0]);
  const auto probs = npz.at("probs").as<float>();
  const auto label = npz.at("label").as<std::uint8_t>();
  EXPECT_EQ(npz.at("probs").shape, (std::vector<std::size_t>{6, 8, 15}));
  EXPECT_EQ(label[0], 2);
  EXPECT_EQ(label[7], 11);
  const float e3 = std::exp(3.0f);
  EXPECT_NEAR(probs[2], e3 / (e3 + 14), 1e-5);  // soft-max of the logits, Eq. (2)
  double sum = 0;
  for (std::size_t c = 0; c < 15; ++c) sum += probs[c];
  EXPECT_NEAR(sum, 1.0, 1e-5);
  SEMFUSE_EXPECT_THROW_WITH(eval::writeSemanticImage(dir / "bad", logits, space, cv::Mat(2, 2, CV_8UC3)), "RGB image");
}

}  // namespace
}  // namespace semfuse

namespace semfuse::eval {
namespace {

TEST(MarkdownToHtml, RendersTheReportSubsetAndEscapesText) {
  const std::string md =
      "# Title <b>\n\nA paragraph with **bold**, `code` and a [link](metrics.json).\n\n"
      "| class | IoU |\n|---|---|\n| road | 95.8 |\n| a & b | **50** |\n\n- one\n- two\n\n![map](img/map_top.png)\n";
  const std::string html = markdownToHtml(md, "t");
  EXPECT_NE(html.find("<h1>Title &lt;b&gt;</h1>"), std::string::npos);
  EXPECT_NE(html.find("<b>bold</b>"), std::string::npos);
  EXPECT_NE(html.find("<code>code</code>"), std::string::npos);
  EXPECT_NE(html.find("<a href=\"metrics.json\">link</a>"), std::string::npos);
  EXPECT_NE(html.find("<tr><th>class</th><th>IoU</th></tr>"), std::string::npos);
  EXPECT_EQ(html.find("---"), std::string::npos);  // the separator row is not a row
  EXPECT_NE(html.find("<tr><td>a &amp; b</td><td><b>50</b></td></tr>"), std::string::npos);
  EXPECT_NE(html.find("<ul>\n<li>one</li>\n<li>two</li>\n</ul>"), std::string::npos);
  EXPECT_NE(html.find("<img src=\"img/map_top.png\" alt=\"map\">"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
}

}  // namespace
}  // namespace semfuse::eval

namespace semfuse::eval {
namespace {

TEST(TopView, TheHighestPointOfAPixelWinsAndNorthIsUp) {
  const core::LabelSpace space = core::LabelSpace::semfuse15();
  const core::ClassId road = space.id("road"), car = space.id("car");
  // A road point and a car point above it in one pixel; another road point 1 m north.
  const std::vector<Eigen::Vector3f> pts = {{0.02f, 0.02f, 0.0f}, {0.03f, 0.03f, 1.5f}, {0.0f, 1.0f, 0.0f}};
  const cv::Mat img = topView(pts, {road, car, road}, space, 0.1, 100);
  ASSERT_EQ(img.cols, 1);
  ASSERT_EQ(img.rows, 10);  // 0.98 m north-south at 0.1 m
  const auto near = [](const cv::Vec3b& got, double b, double g, double r) {
    EXPECT_NEAR(got[0], b, 1.0);
    EXPECT_NEAR(got[1], g, 1.0);
    EXPECT_NEAR(got[2], r, 1.0);
  };
  const auto c = space.colorOf(car), rd = space.colorOf(road);
  near(img.at<cv::Vec3b>(9, 0), c[2], c[1], c[0]);  // south: the car over the road, highest, full brightness
  near(img.at<cv::Vec3b>(0, 0), 0.7 * rd[2], 0.7 * rd[1], 0.7 * rd[0]);  // north: the road, lowest
  EXPECT_EQ(img.at<cv::Vec3b>(5, 0), cv::Vec3b(40, 40, 40));  // no point: background
  SEMFUSE_EXPECT_THROW_WITH(topView(pts, {road}, space), "one label per point");
}

}  // namespace
}  // namespace semfuse::eval
