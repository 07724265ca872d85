#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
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

}  // namespace
}  // namespace semfuse
