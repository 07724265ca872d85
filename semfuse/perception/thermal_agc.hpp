#pragma once
/// Automatic gain control of a 16-bit radiometric thermal image to 8 bit (paper Sec. 3.2:
/// "AGC adapts and scales the 16-bit raw images to 8-bit, exploiting the full 8-bit value
/// range"), as FLIR cameras do it: plateau histogram equalisation (each raw value's share of
/// the histogram clipped at a plateau, so large uniform areas do not take all grey levels),
/// mixed with a linear stretch between tail-rejection percentiles.

#include <opencv2/core.hpp>

namespace semfuse::perception {

struct ThermalAgcConfig {
  double tail_rejection = 0.005;  ///< share of pixels clipped at each end of the range
  double plateau = 0.03;          ///< max share of the pixels one raw value may carry
  double linear_mix = 0.25;       ///< 0 = pure equalisation, 1 = pure linear stretch
  void validate() const;
};

/// 16UC1 raw to 8UC1. A constant image maps to mid-grey.
cv::Mat thermalAgc(const cv::Mat& raw16, const ThermalAgcConfig& config = {});

}  // namespace semfuse::perception
