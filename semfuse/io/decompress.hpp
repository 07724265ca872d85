#pragma once
/// Decompression of the chunks of bags (MCAP: zstd, lz4; ROS 1: bz2, lz4) and of .npz entries
/// (raw deflate) into exactly the size their record declares. The output grows as the data expand, so a forged size costs
/// nothing, and no chunk may exceed kMaxChunkBytes. std::runtime_error for anything else.

#include <cstdint>
#include <string>
#include <string_view>

namespace semfuse::io {

enum class Codec { kZstd, kLz4Frame, kBzip2, kDeflateRaw };
inline constexpr std::uint64_t kMaxChunkBytes = std::uint64_t{1} << 30;

std::string decompressExactly(Codec codec, std::string_view data, std::uint64_t size);

}  // namespace semfuse::io
