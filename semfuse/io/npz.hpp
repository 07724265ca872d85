#pragma once
/// NumPy .npz archives: a zip of .npy arrays, deflate-compressed, so that a sequence's scans
/// are compact on disk and open with nothing but numpy: `np.load("000000.npz")["range_m"]`.
/// Written with zlib; read back with CRC checks, errors naming the file and the array.

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace semfuse::io {

/// One array: numpy dtype descr ("<f4", "<u2", "|u1", "<u4", "<f8", ...), C-order shape.
struct NpyArray {
  std::string descr;
  std::vector<std::size_t> shape;
  std::vector<char> data;

  std::size_t count() const;
  std::size_t itemSize() const;
  /// Copies the data out as T, which must match the descr (std::invalid_argument else).
  template <typename T>
  std::vector<T> as() const;
};

/// The descr of a C++ element type.
template <typename T>
const char* npyDescr();

/// Builds an array from typed data.
template <typename T>
NpyArray makeNpyArray(const std::vector<T>& values, std::vector<std::size_t> shape);

/// Writes arrays into `path` (atomically); `level` is the zlib compression level (1 = fast).
void writeNpz(const std::filesystem::path& path, const std::map<std::string, NpyArray>& arrays,
              int level = 1);
/// Reads every array of an .npz file.
std::map<std::string, NpyArray> readNpz(const std::filesystem::path& path);

}  // namespace semfuse::io
