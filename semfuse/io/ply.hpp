#pragma once
/// PLY point clouds (Stanford polygon format, vertices only). Writes binary little endian
/// with the cloud's stamp (a "comment stamp_s T" line, read back by readPly) and x, y, z,
/// intensity, t, ring, and when the cloud has classes label (uint8, 255 =
/// unknown), red, green, blue (class colour) and optionally prob_0..prob_{C-1}. Reads ascii
/// and binary little-endian files from any tool (CloudCompare, Open3D, PCL); faces and other
/// elements after the vertices are ignored.

#include <filesystem>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/io/columns.hpp"

namespace semfuse::io {

void writePly(const std::filesystem::path& path, const core::PointCloud& cloud,
              const core::LabelSpace* space = nullptr, const CloudColumnsOptions& options = {});
/// Writes `n` vertices of arbitrary columns (each with n values), binary little endian, with a
/// header "comment" line for each of `comments`.
void writePlyColumns(const std::filesystem::path& path, std::size_t n, const std::vector<Column>& columns,
                     const std::vector<std::string>& comments = {"semfuse point cloud"});
/// Errors (core::FileError) name the header line or the vertex and byte offset at fault.
core::PointCloud readPly(const std::filesystem::path& path);

/// Header and raw columns of a PLY file (what `semfuse info` shows).
std::vector<Column> readPlyColumns(const std::filesystem::path& path);

}  // namespace semfuse::io
