#pragma once
/// The allocentric semantic voxel map (paper Sec. 3.4): a sparse voxel hash map, each voxel
/// with C class log-probabilities, its mean position and point count. A scan is integrated
/// by merging all of its points in a voxel first (the product of their distributions, as a
/// sum of logs) and then fusing that per-scan distribution into the voxel by the log-space
/// Bayes rule (Eq. 8 as Eq. 13-17). A fixed-size deque of the last n scans per voxel gives a
/// finite time horizon; entries leaving it are dropped or folded into an infinite-horizon
/// estimate.
///
/// Storage is structure-of-arrays over a dense voxel index (VoxelIndex maps a cell to it),
/// so that integration, queries and export stream through contiguous memory.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/hash.hpp"
#include "semfuse/mapping/voxel_index.hpp"
#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/mapping/voxel_index.hpp"

namespace semfuse::mapping {

enum class HorizonMode {
  kDrop,  ///< a scan leaving the deque is forgotten
  kFold,  ///< ... or fused into the infinite-horizon estimate
};
/// "drop" and "fold"; parseHorizonMode throws std::invalid_argument listing the choices.
const char* horizonModeName(HorizonMode mode);
HorizonMode parseHorizonMode(const std::string& name);

struct SemanticMapConfig {
  double voxel_size_m = 0.25;
  /// n of the deque: the last n scans that observed a voxel. 0: no deque, every scan goes
  /// straight into the infinite-horizon estimate (the classic recursive Bayes map).
  std::size_t horizon_scans = 10;
  HorizonMode horizon_mode = HorizonMode::kDrop;
  double crop_radius_m = 0.0;  ///< > 0: after each scan, voxels farther from the sensor go
  std::size_t max_voxels = 0;  ///< > 0: beyond it, the least recently observed voxels go
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Which estimate a query reads.
enum class Horizon {
  kShort,     ///< the deque (the last n scans); the infinite one when n = 0
  kInfinite,  ///< everything ever integrated (kFold, or n = 0)
};

struct MapStats {
  std::size_t scans = 0;
  std::uint64_t points_integrated = 0;
  std::uint64_t points_non_finite = 0;    ///< NaN or infinite coordinate: skipped
  std::uint64_t points_out_of_range = 0;  ///< beyond the cell index range (+-2^20 voxels): skipped
  std::uint64_t voxel_updates = 0;        ///< per-scan distributions fused into voxels
  std::uint64_t voxels_cropped = 0, voxels_evicted = 0;
};

/// One voxel as a query returns it.
struct Voxel {
  std::size_t index = 0;
  Eigen::Vector3i cell = Eigen::Vector3i::Zero();
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();  ///< mean of the points integrated, world frame
  std::uint32_t count = 0;                         ///< points integrated
  core::ClassId label = core::kUnknownClass;       ///< argmax
  float confidence = 0.0f;                         ///< probability of the argmax
  float entropy = 0.0f;                            ///< nats
};

class SemanticMap {
 public:
  SemanticMap(SemanticMapConfig config, std::size_t num_classes);

  /// Integrates one scan: `cloud` holds points in a sensor frame S with their C
  /// log-probabilities, `T_W_S` the sensor pose (for a rolling scan, de-skew first or pass
  /// points already in W with the identity). Non-finite points are skipped and counted.
  /// Throws std::invalid_argument when the cloud's class count is not the map's.
  /// `crop_centre_W`: where crop_radius_m is measured from (default: T_W_S's origin; give
  /// the sensor's position when the points are already de-skewed into W).
  void integrate(const core::PointCloud& cloud, const geometry::SE3& T_W_S,
                 const std::optional<Eigen::Vector3d>& crop_centre_W = std::nullopt);

  /// Room for `voxels` voxels, so that growing to them never reallocates (a real-time
  /// map reserves its bound: reallocating the per-voxel arrays stalled integration by
  /// hundreds of milliseconds). Untouched memory is not resident.
  void reserve(std::size_t voxels);
  const SemanticMapConfig& config() const { return config_; }
  std::size_t numClasses() const { return classes_; }
  std::size_t size() const { return keys_.size(); }
  const MapStats& stats() const { return stats_; }
  /// Bytes of voxel storage (arrays and hash map) per voxel, at the current size.
  double bytesPerVoxel() const;

  Eigen::Vector3i cellOf(const Eigen::Vector3d& p_W) const;
  Eigen::Vector3d cellCenter(const Eigen::Vector3i& cell) const;

  /// The voxel of index i (0 <= i < size()) and its class distribution.
  Voxel voxel(std::size_t i, Horizon h = Horizon::kShort) const;
  /// Normalised log-probabilities of voxel i into out[0..C). Throws std::invalid_argument
  /// for kInfinite in kDrop mode with n > 0 (the map keeps no such estimate).
  void logProbs(std::size_t i, float* out, Horizon h = Horizon::kShort) const;

  // Queries.
  /// The voxel containing p_W, if the map has it.
  std::optional<Voxel> at(const Eigen::Vector3d& p_W, Horizon h = Horizon::kShort) const;
  /// The map's voxels that the segment from `from` to `to` passes through, in order
  /// (3-D DDA, Amanatides and Woo).
  std::vector<Voxel> alongRay(const Eigen::Vector3d& from, const Eigen::Vector3d& to, Horizon h = Horizon::kShort) const;
  /// The voxels whose cell centre lies in the axis-aligned box.
  std::vector<Voxel> inBox(const Eigen::Vector3d& min, const Eigen::Vector3d& max, Horizon h = Horizon::kShort) const;

  /// Whole-map persistence: a versioned binary file with a CRC-32, written atomically. A
  /// corrupt, truncated or foreign file is a core::FileError naming what is wrong.
  void save(const std::filesystem::path& path) const;
  /// The compact form: per voxel its cell, point count (saturated at 65535) and the class
  /// distribution of horizon `h` as binary16 log-probabilities (floored at -60): 10 + 2 C
  /// bytes, 40 at C = 15, against the full state's ~630. Enough for queries and evaluation,
  /// not for resuming a run (no deque, no means: load() gives the cell centres).
  void saveCompact(const std::filesystem::path& path, Horizon h = Horizon::kShort) const;
  /// Either form (by its magic). A compact map loads as a map of horizon 0 whose estimate is
  /// the saved distribution.
  static SemanticMap load(const std::filesystem::path& path);
  /// True when both maps hold the same voxels with bit-identical contents.
  bool identical(const SemanticMap& other) const;

 private:
  static SemanticMap loadCompact(const std::vector<char>& data, const std::filesystem::path& path);
  std::size_t ringSize() const { return config_.horizon_scans; }
  bool hasInfinite() const { return config_.horizon_scans == 0 || config_.horizon_mode == HorizonMode::kFold; }
  std::uint32_t newVoxel(std::uint64_t key);
  void remove(std::size_t i);
  void fuseScan(std::size_t i, const float* scan_log_probs);
  void crop(const Eigen::Vector3d& centre);
  void evict();

  SemanticMapConfig config_;
  std::size_t classes_;
  double inv_voxel_;
  VoxelIndex index_;
  // Per voxel, structure of arrays.
  std::vector<std::uint64_t> keys_;
  std::vector<Eigen::Vector3f> means_;
  std::vector<std::uint32_t> counts_;
  std::vector<std::uint32_t> last_scan_;  ///< scan number of the last observation
  std::vector<std::uint8_t> ring_head_, ring_len_;  ///< deque: oldest entry, entries held
  std::vector<float> ring_;      ///< n x C per voxel: per-scan log distributions
  std::vector<float> infinite_;  ///< C per voxel, when hasInfinite()
  MapStats stats_;
  // Per-scan scratch, kept to avoid allocation.
  std::vector<std::uint32_t> touched_;
  struct Item {
    std::uint32_t point, position;
    std::uint64_t key;
    Eigen::Vector3d p_W;
  };
  std::vector<Item> items_;
  std::vector<float> acc_probs_;
  std::vector<Eigen::Vector3d> acc_pos_;
  std::vector<std::uint32_t> acc_n_;
};

}  // namespace semfuse::mapping
