#pragma once
/// PCD point clouds (PCL's format, v0.7). Writes DATA binary with x, y, z, intensity, t,
/// ring and label (when present) fields, plus rgb packed as PCL does and probabilities on
/// request. Reads DATA ascii and binary files; binary_compressed is refused with a clear
/// message (convert it with pcl_convert_pcd_ascii_binary).

#include <filesystem>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/io/columns.hpp"

namespace semfuse::io {

void writePcd(const std::filesystem::path& path, const core::PointCloud& cloud,
              const core::LabelSpace* space = nullptr, const CloudColumnsOptions& options = {});
/// Errors (core::FileError) name the header field or the point and byte offset at fault.
core::PointCloud readPcd(const std::filesystem::path& path);
std::vector<Column> readPcdColumns(const std::filesystem::path& path);

}  // namespace semfuse::io
