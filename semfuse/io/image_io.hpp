#pragma once
/// Images through OpenCV: reading with errors that name the file, atomic writing.

#include <filesystem>
#include <opencv2/core.hpp>
#include <vector>

namespace semfuse::io {

/// Reads an image as stored (8/16-bit, 1/3/4 channels; colour in OpenCV's BGR order).
/// core::FileError when the file is missing or not a decodable image.
cv::Mat readImage(const std::filesystem::path& path, int imread_flags = -1 /*IMREAD_UNCHANGED*/);
/// Encodes by the file extension (.png, .jpg, ...) with OpenCV's imwrite parameters and
/// writes atomically.
void writeImage(const std::filesystem::path& path, const cv::Mat& image, const std::vector<int>& params = {});

}  // namespace semfuse::io
