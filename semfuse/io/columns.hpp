#pragma once
/// Named, typed columns of per-point values: the common ground of the PLY and PCD readers and
/// writers, so that both map the same field names onto a PointCloud in one place.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"

namespace semfuse::io {

enum class ScalarType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

std::size_t scalarSize(ScalarType type);
/// Reads one little-endian value of the type at `p` as a double.
double readScalar(ScalarType type, const char* p);
/// Writes a value as the type, little endian, at `p`.
void writeScalar(ScalarType type, double value, char* p);

struct Column {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  std::vector<double> values;
};

/// Throws core::FileError naming `path` when `n` points cannot fit in the `available` bytes
/// after a header, at `min_point_bytes` a point at the least (binary: the stride; ascii: a
/// digit and a separator per value). Readers check before they allocate their columns, so a
/// forged count costs nothing.
void checkPointsFit(std::size_t n, std::size_t min_point_bytes, std::size_t available, const std::filesystem::path& path);

/// What to write besides positions.
struct CloudColumnsOptions {
  bool probabilities = false;  ///< prob_0..prob_{C-1} (probabilities, not logs)
  bool colors = true;          ///< red, green, blue from the label's class colour
};

/// Columns x, y, z, intensity, t (time offset), ring, then label (argmax or cloud labels,
/// 255 = unknown) and colours when the cloud has classes, and probabilities on request.
std::vector<Column> columnsFromCloud(const core::PointCloud& cloud, const core::LabelSpace* space,
                                     const CloudColumnsOptions& options);

/// A PointCloud from columns: x, y, z required; intensity (or reflectance, remission,
/// scalar_intensity), t / time, ring, label, prob_K optional; others ignored. Errors name
/// `path` and the point index (non-finite coordinate, label above 255, bad probabilities).
core::PointCloud cloudFromColumns(const std::vector<Column>& columns,
                                  const std::filesystem::path& path);

}  // namespace semfuse::io
