#pragma once
/// PyTorch's legacy (pre-1.6) `torch.save` format of a state dict, read without Python or
/// LibTorch: third-party weights (the ESPNetv2 Cityscapes files) come this way. The file is
/// five pickles back to back (magic number, protocol version, system info, the object, the
/// sorted storage keys), then each storage's raw data as an int64 element count and the
/// elements (little-endian). The object is an OrderedDict of name -> tensor, each tensor a
/// `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)` call whose
/// storage is a persistent id `('storage', torch.FloatStorage, key, location, numel)`.
/// Only what a state dict needs is interpreted: an opcode or callable outside that is an
/// error naming the file and the byte offset, never a guess.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace semfuse::io {

enum class TorchDType { kFloat32, kFloat64, kFloat16, kInt64, kInt32, kInt16, kInt8, kUInt8, kBool };
/// "float32", "int64", ...
const char* torchDTypeName(TorchDType dtype);
/// Bytes per element.
std::size_t torchDTypeSize(TorchDType dtype);

/// One tensor of a state dict, its elements copied into row-major (contiguous) order.
struct StoredTensor {
  std::string name;
  TorchDType dtype = TorchDType::kFloat32;
  std::vector<std::int64_t> shape;
  std::vector<unsigned char> bytes;  ///< numel * torchDTypeSize(dtype), little-endian, row-major
  std::int64_t numel() const;
  /// The elements as floats (float32 and float64 storages only; std::invalid_argument otherwise).
  std::vector<float> toFloats() const;
  /// "3x3x1x1".
  std::string shapeString() const;
};

/// The tensors of a state dict in the file's order.
struct StateDict {
  std::filesystem::path file;
  std::vector<StoredTensor> tensors;
  /// nullptr when absent.
  const StoredTensor* find(const std::string& name) const;
};

/// Reads a legacy-format `torch.save` of a state dict. A missing, truncated or malformed
/// file, the newer zip format, a big-endian file, an unknown opcode or callable, a storage
/// whose recorded size disagrees with its data, or a view outside its storage is a
/// core::FileError naming the file (and the byte offset or the tensor where there is one).
StateDict readLegacyTorchStateDict(const std::filesystem::path& path);
/// The same from bytes in memory; `name` stands for the file in errors.
StateDict parseLegacyTorchStateDict(const std::vector<unsigned char>& bytes, const std::filesystem::path& name);

}  // namespace semfuse::io
