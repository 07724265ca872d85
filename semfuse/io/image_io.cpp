#include "semfuse/io/image_io.hpp"

#include <opencv2/imgcodecs.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

cv::Mat readImage(const std::filesystem::path& path, int imread_flags) {
  if (!std::filesystem::is_regular_file(path)) throw core::FileError(path, "no such image file");
  // Decode from memory: cv::imread gives no reason on failure, and this keeps one error path.
  const std::vector<char> bytes = readBinaryFile(path);
  cv::Mat image;
  try {
    image = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U,
                                 const_cast<char*>(bytes.data())),
                         imread_flags);
  } catch (const cv::Exception& e) {
    throw core::FileError(path, std::string("cannot decode image: ") + e.what());
  }
  if (image.empty()) throw core::FileError(path, "not a decodable image (truncated or unknown format)");
  return image;
}

void writeImage(const std::filesystem::path& path, const cv::Mat& image, const std::vector<int>& params) {
  if (image.empty()) throw core::FileError(path, "refusing to write an empty image");
  std::vector<uchar> buffer;
  try {
    if (!cv::imencode(path.extension().string(), image, buffer, params)) {
      throw core::FileError(path, "cannot encode image as " + path.extension().string());
    }
  } catch (const cv::Exception& e) {
    throw core::FileError(path, std::string("cannot encode image: ") + e.what());
  }
  atomicWriteBytes(path, buffer.data(), buffer.size());
}

}  // namespace semfuse::io
