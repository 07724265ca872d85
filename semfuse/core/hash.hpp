#pragma once
/// Hashing of integer keys and 3-D cells. libstdc++'s std::hash<uint64_t> is the identity,
/// which turns the packed, highly regular cell keys of a voxel grid into long probe chains;
/// every hash map of cells here uses MixHash instead.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

namespace semfuse::core {

/// A 64-bit mix (splitmix64 finaliser): every input bit affects every output bit.
inline std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

struct MixHash {
  std::size_t operator()(std::uint64_t k) const { return static_cast<std::size_t>(mix64(k)); }
};

/// Packs an integer cell, each coordinate in [-2^20, 2^20), into one key (21 bits each).
inline std::uint64_t packCell(const Eigen::Vector3i& c) {
  return (static_cast<std::uint64_t>(c.x() + (1 << 20)) << 42) | (static_cast<std::uint64_t>(c.y() + (1 << 20)) << 21) |
         static_cast<std::uint64_t>(c.z() + (1 << 20));
}

inline Eigen::Vector3i unpackCell(std::uint64_t k) {
  constexpr std::uint64_t kMask = (1u << 21) - 1;
  return {static_cast<int>((k >> 42) & kMask) - (1 << 20), static_cast<int>((k >> 21) & kMask) - (1 << 20),
          static_cast<int>(k & kMask) - (1 << 20)};
}

/// True when every coordinate fits packCell().
inline bool packableCell(const Eigen::Vector3i& c) {
  return (c.array() >= -(1 << 20)).all() && (c.array() < (1 << 20)).all();
}

}  // namespace semfuse::core
