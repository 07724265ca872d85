#pragma once
/// Cell -> voxel index, in blocks of 4 x 4 x 4 cells: one hash lookup per block, a dense
/// array inside it. Consecutive points of a scan mostly fall into the block of the point
/// before, so most lookups skip the hash map, and a block's 256 bytes stay in cache
/// (bench_mapping measures the choice).

#include <Eigen/Core>
#include <cstdint>
#include <tsl/robin_map.h>
#include <vector>

#include "semfuse/core/hash.hpp"

namespace semfuse::mapping {

class VoxelIndex {
 public:
  static constexpr std::uint32_t kNone = 0xffffffffu;

  /// A cell's entry: its voxel index and, in the same cache line, scratch that the map
  /// uses while integrating one scan (which scan last touched it, its accumulator there).
  struct Entry {
    std::uint32_t voxel = kNone;
    std::uint32_t scan = 0, local = 0;
  };

  /// The voxel index of `cell`, or kNone. Cells must be core::packableCell().
  std::uint32_t find(const Eigen::Vector3i& cell) const {
    const auto it = blocks_.find(blockKey(cell));
    return it == blocks_.end() ? kNone : slots_[it->second * kVolume + local(cell)].voxel;
  }
  /// The position of `cell`'s entry, its block created if needed. Positions stay valid
  /// until the cell is erased; a new block may move the entries (use entry(), not
  /// references, across calls).
  std::uint32_t position(const Eigen::Vector3i& cell) {
    const std::uint64_t key = blockKey(cell);
    if (key != last_key_ || last_block_ == kNone) {
      last_key_ = key;
      const auto it = blocks_.find(key);
      if (it != blocks_.end()) {
        last_block_ = it->second;
      } else {
        last_block_ = newBlock();
        blocks_.emplace(key, last_block_);
      }
    }
    return static_cast<std::uint32_t>(last_block_ * kVolume + local(cell));
  }
  Entry& entry(std::uint32_t position) { return slots_[position]; }
  /// Stores a voxel index into an empty entry.
  void occupy(std::uint32_t position, std::uint32_t voxel) {
    slots_[position].voxel = voxel;
    ++used_[position / kVolume];
  }
  /// The entry of `cell`, voxel kNone when the cell is new (then the caller must store an
  /// index: it counts as occupied); valid until the next call.
  Entry& slot(const Eigen::Vector3i& cell) {
    const std::uint32_t pos = position(cell);
    Entry& s = slots_[pos];
    if (s.voxel == kNone) ++used_[pos / kVolume];
    return s;
  }
  /// Forgets `cell`; a block that empties goes back to the free list.
  void erase(const Eigen::Vector3i& cell) {
    const std::uint64_t key = blockKey(cell);
    const auto it = blocks_.find(key);
    if (it == blocks_.end()) return;
    const std::uint32_t b = it->second;
    Entry& s = slots_[b * kVolume + local(cell)];
    if (s.voxel == kNone) return;
    s = Entry{};
    if (--used_[b] == 0) {
      blocks_.erase(it);
      free_.push_back(b);
      if (last_block_ == b) last_block_ = kNone;
    }
  }
  /// Room for `blocks` blocks without reallocation or rehashing.
  void reserve(std::size_t blocks) {
    blocks_.reserve(blocks);
    slots_.reserve(blocks * kVolume);
    used_.reserve(blocks);
  }
  std::size_t blocks() const { return blocks_.size(); }
  std::size_t bytes() const {
    return slots_.capacity() * sizeof(Entry) + used_.capacity() * sizeof(std::uint16_t) +
           free_.capacity() * sizeof(std::uint32_t) + blocks_.bucket_count() * (sizeof(std::pair<std::uint64_t, std::uint32_t>) + 8);
  }

 private:
  static constexpr std::size_t kVolume = 64;
  static std::uint64_t blockKey(const Eigen::Vector3i& c) {
    return core::packCell({c.x() >> 2, c.y() >> 2, c.z() >> 2});  // arithmetic shift: floor division by 4
  }
  static std::size_t local(const Eigen::Vector3i& c) {
    return static_cast<std::size_t>((c.x() & 3) | ((c.y() & 3) << 2) | ((c.z() & 3) << 4));
  }
  std::uint32_t newBlock() {
    std::uint32_t b;
    if (!free_.empty()) {
      b = free_.back();
      free_.pop_back();
      std::fill_n(slots_.begin() + static_cast<std::ptrdiff_t>(b * kVolume), kVolume, Entry{});
    } else {
      b = static_cast<std::uint32_t>(used_.size());
      slots_.resize(slots_.size() + kVolume, Entry{});
      used_.push_back(0);
    }
    used_[b] = 0;
    return b;
  }

  tsl::robin_map<std::uint64_t, std::uint32_t, core::MixHash> blocks_;
  std::vector<Entry> slots_;  ///< kVolume per block
  std::vector<std::uint16_t> used_;   ///< voxels per block
  std::vector<std::uint32_t> free_;   ///< emptied blocks, for reuse
  std::uint64_t last_key_ = 0;
  std::uint32_t last_block_ = kNone;
};

}  // namespace semfuse::mapping
