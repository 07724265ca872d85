#include "semfuse/mapping/semantic_map.hpp"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::mapping {

const char* horizonModeName(HorizonMode mode) { return mode == HorizonMode::kDrop ? "drop" : "fold"; }

HorizonMode parseHorizonMode(const std::string& name) {
  if (name == "drop") return HorizonMode::kDrop;
  if (name == "fold") return HorizonMode::kFold;
  throw std::invalid_argument("'" + name + "' is not one of drop, fold");
}
namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

}  // namespace

void SemanticMapConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("SemanticMapConfig." + f + ": " + why); };
  if (!(voxel_size_m > 0) || !std::isfinite(voxel_size_m)) bad("voxel_size_m", "must be positive");
  if (horizon_scans > 255) bad("horizon_scans", "at most 255 scans");
  if (!(crop_radius_m >= 0)) bad("crop_radius_m", "must be >= 0");
}

SemanticMap::SemanticMap(SemanticMapConfig config, std::size_t num_classes)
    : config_(config), classes_(num_classes), inv_voxel_(1.0 / config.voxel_size_m) {
  config_.validate();
  if (classes_ < 2 || classes_ > 255) throw std::invalid_argument("SemanticMap: needs 2 to 255 classes");
}

double SemanticMap::bytesPerVoxel() const {
  if (keys_.empty()) return 0.0;
  const double arrays = keys_.capacity() * sizeof(std::uint64_t) + means_.capacity() * sizeof(Eigen::Vector3f) +
                        (counts_.capacity() + last_scan_.capacity()) * sizeof(std::uint32_t) +
                        ring_head_.capacity() + ring_len_.capacity() + (ring_.capacity() + infinite_.capacity()) * sizeof(float);
  // robin_map buckets: the key-value pair plus its probe distance and truncated hash.
  return (arrays + static_cast<double>(index_.bytes())) / static_cast<double>(keys_.size());
}

Eigen::Vector3i SemanticMap::cellOf(const Eigen::Vector3d& p) const {
  // floor() by truncation and correction: std::floor is a libm call on the x86-64 baseline
  // (no SSE4.1 round), and this runs once per point. Out-of-range values saturate far
  // outside the packable range and are rejected there.
  auto fl = [](double x) {
    if (!(std::abs(x) < 1e9)) return x < 0 ? -(1 << 30) : (1 << 30);
    const int i = static_cast<int>(x);
    return i - (x < i);
  };
  return {fl(p.x() * inv_voxel_), fl(p.y() * inv_voxel_), fl(p.z() * inv_voxel_)};
}

Eigen::Vector3d SemanticMap::cellCenter(const Eigen::Vector3i& c) const {
  return (c.cast<double>().array() + 0.5) * config_.voxel_size_m;
}

void SemanticMap::reserve(std::size_t voxels) {
  keys_.reserve(voxels);
  means_.reserve(voxels);
  counts_.reserve(voxels);
  last_scan_.reserve(voxels);
  ring_head_.reserve(voxels);
  ring_len_.reserve(voxels);
  ring_.reserve(voxels * ringSize() * classes_);
  if (hasInfinite()) infinite_.reserve(voxels * classes_);
  index_.reserve(voxels / 8);  // a block holds 4x4x4 cells; observed surfaces fill about 8 of them
}

std::uint32_t SemanticMap::newVoxel(std::uint64_t key) {
  keys_.push_back(key);
  means_.emplace_back(Eigen::Vector3f::Zero());
  counts_.push_back(0);
  last_scan_.push_back(0);
  ring_head_.push_back(0);
  ring_len_.push_back(0);
  ring_.resize(ring_.size() + ringSize() * classes_, 0.0f);
  if (hasInfinite()) infinite_.resize(infinite_.size() + classes_, 0.0f);  // uniform, up to its normaliser
  return static_cast<std::uint32_t>(keys_.size() - 1);
}

void SemanticMap::remove(std::size_t i) {
  // Swap with the last voxel, so that the arrays stay dense.
  const std::size_t last = keys_.size() - 1;
  index_.erase(core::unpackCell(keys_[i]));
  if (i != last) {
    keys_[i] = keys_[last];
    means_[i] = means_[last];
    counts_[i] = counts_[last];
    last_scan_[i] = last_scan_[last];
    ring_head_[i] = ring_head_[last];
    ring_len_[i] = ring_len_[last];
    std::copy_n(ring_.begin() + static_cast<std::ptrdiff_t>(last * ringSize() * classes_), ringSize() * classes_,
                ring_.begin() + static_cast<std::ptrdiff_t>(i * ringSize() * classes_));
    if (hasInfinite()) {
      std::copy_n(infinite_.begin() + static_cast<std::ptrdiff_t>(last * classes_), classes_,
                  infinite_.begin() + static_cast<std::ptrdiff_t>(i * classes_));
    }
    index_.slot(core::unpackCell(keys_[i])).voxel = static_cast<std::uint32_t>(i);
  }
  keys_.pop_back();
  means_.pop_back();
  counts_.pop_back();
  last_scan_.pop_back();
  ring_head_.pop_back();
  ring_len_.pop_back();
  ring_.resize(ring_.size() - ringSize() * classes_);
  if (hasInfinite()) infinite_.resize(infinite_.size() - classes_);
}

void SemanticMap::fuseScan(std::size_t i, const float* scan) {
  const std::size_t n = ringSize(), C = classes_;
  // Stored distributions are kept relative to their maximum (core::shiftToMaxLog): the
  // normaliser S of Eq. (13) is a constant that every read cancels, so integration needs no
  // exp at all; reads apply Eq. (13)-(17) in full.
  auto fold = [C](float* inf, const float* obs) {
    for (std::size_t c = 0; c < C; ++c) inf[c] += obs[c];  // Eq. (14)
    core::shiftToMaxLog(inf, C);
  };
  if (n == 0) {
    fold(&infinite_[i * C], scan);
    return;
  }
  float* ring = &ring_[i * n * C];
  if (ring_len_[i] == n) {  // the oldest scan leaves the horizon
    if (config_.horizon_mode == HorizonMode::kFold) fold(&infinite_[i * C], ring + ring_head_[i] * C);
    ring_head_[i] = static_cast<std::uint8_t>((ring_head_[i] + 1) % n);
    --ring_len_[i];
  }
  std::copy_n(scan, C, ring + ((ring_head_[i] + ring_len_[i]) % n) * C);
  ++ring_len_[i];
}

void SemanticMap::integrate(const core::PointCloud& cloud, const geometry::SE3& T_W_S,
                            const std::optional<Eigen::Vector3d>& crop_centre_W) {
  const std::size_t C = classes_;
  if (cloud.numClasses() != C) {
    throw std::invalid_argument("SemanticMap::integrate: the cloud has " + std::to_string(cloud.numClasses()) +
                                " class log-probabilities per point, the map " + std::to_string(C));
  }
  ++stats_.scans;
  const auto scan_no = static_cast<std::uint32_t>(stats_.scans);
  const Eigen::Matrix3d R = T_W_S.rotation().toRotationMatrix();
  const Eigen::Vector3d t = T_W_S.translation();
  touched_.clear();
  acc_probs_.clear();
  acc_pos_.clear();
  acc_n_.clear();
  // Merge the scan's points per voxel: the product of their distributions, a sum of logs.
  // In chunks: first every point's cell and index position (the block hash is small and
  // stays in cache), then the entries, prefetched a few points ahead: the entries and the
  // accumulators are where the cache misses are.
  constexpr std::size_t kChunk = 2048, kAhead = 8;
  std::uint32_t last_position = kNone, local = kNone;
  for (std::size_t first = 0; first < cloud.size(); first += kChunk) {
    items_.clear();
    for (std::size_t k = first; k < std::min(cloud.size(), first + kChunk); ++k) {
      if (!cloud.positions[k].allFinite()) {
        ++stats_.points_non_finite;
        continue;
      }
      const Eigen::Vector3d p = R * cloud.positions[k].cast<double>() + t;
      const Eigen::Vector3i cell = cellOf(p);
      if (!core::packableCell(cell)) {
        ++stats_.points_out_of_range;
        continue;
      }
      items_.push_back({static_cast<std::uint32_t>(k), index_.position(cell), core::packCell(cell), p});
    }
    for (std::size_t j = 0; j < items_.size(); ++j) {
      if (j + kAhead < items_.size()) __builtin_prefetch(&index_.entry(items_[j + kAhead].position));
      const Item& it = items_[j];
      if (it.position != last_position || local == kNone) {  // neighbouring points mostly share a voxel
        last_position = it.position;
        VoxelIndex::Entry& e = index_.entry(it.position);
        if (e.voxel == kNone) index_.occupy(it.position, newVoxel(it.key));
        if (e.scan != scan_no) {  // the scan's first point in the voxel
          e.scan = scan_no;
          e.local = static_cast<std::uint32_t>(touched_.size());
          touched_.push_back(e.voxel);
          acc_probs_.resize(acc_probs_.size() + C, 0.0f);
          acc_pos_.emplace_back(Eigen::Vector3d::Zero());
          acc_n_.push_back(0);
        }
        local = e.local;
      }
      float* acc = &acc_probs_[static_cast<std::size_t>(local) * C];
      const float* lp = cloud.logProbs(it.point);
      for (std::size_t c = 0; c < C; ++c) acc[c] += lp[c];  // Eq. (14) over the scan's points
      acc_pos_[local] += it.p_W;
      ++acc_n_[local];
      ++stats_.points_integrated;
    }
  }
  // Then one Bayes update per voxel with the scan's distribution.
  for (std::size_t j = 0; j < touched_.size(); ++j) {
    const std::size_t i = touched_[j];
    float* scan = &acc_probs_[j * C];
    core::shiftToMaxLog(scan, C);  // the per-scan distribution, up to its normaliser
    fuseScan(i, scan);
    const double n_old = counts_[i], n_new = acc_n_[j];
    means_[i] = ((means_[i].cast<double>() * n_old + acc_pos_[j]) / (n_old + n_new)).cast<float>();
    counts_[i] += acc_n_[j];
    last_scan_[i] = scan_no;
    ++stats_.voxel_updates;
  }
  if (config_.crop_radius_m > 0) crop(crop_centre_W.value_or(t));
  if (config_.max_voxels > 0 && keys_.size() > config_.max_voxels) evict();
}

void SemanticMap::crop(const Eigen::Vector3d& centre) {
  const float r2 = static_cast<float>(config_.crop_radius_m * config_.crop_radius_m);
  const Eigen::Vector3f c = centre.cast<float>();
  for (std::size_t i = keys_.size(); i-- > 0;) {  // downwards: remove() moves the last voxel into i
    if ((means_[i] - c).squaredNorm() > r2) {
      remove(i);
      ++stats_.voxels_cropped;
    }
  }
}

void SemanticMap::evict() {
  // The least recently observed voxels go first.
  const std::size_t excess = keys_.size() - config_.max_voxels;
  std::vector<std::uint32_t> order(keys_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
  std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(excess - 1), order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return last_scan_[a] < last_scan_[b] || (last_scan_[a] == last_scan_[b] && a < b); });
  order.resize(excess);
  std::sort(order.begin(), order.end(), std::greater<>());  // downwards, as in crop()
  for (std::uint32_t i : order) remove(i);
  stats_.voxels_evicted += excess;
}

void SemanticMap::logProbs(std::size_t i, float* out, Horizon h) const {
  const std::size_t n = ringSize(), C = classes_;
  if (n == 0) {
    std::copy_n(&infinite_[i * C], C, out);
    core::normalizeLog(out, C);  // Eq. (13), (17)
    return;
  }
  if (h == Horizon::kInfinite) {
    if (!hasInfinite()) throw std::invalid_argument("SemanticMap: no infinite-horizon estimate in drop mode");
    std::copy_n(&infinite_[i * C], C, out);
  } else {
    std::fill_n(out, C, 0.0f);
  }
  // The deque's scans: S_i = sum of their L_i (Eq. 14), then Eq. (13) with (17).
  const float* ring = &ring_[i * n * C];
  for (std::size_t e = 0; e < ring_len_[i]; ++e) {
    const float* entry = ring + ((ring_head_[i] + e) % n) * C;
    for (std::size_t c = 0; c < C; ++c) out[c] += entry[c];
  }
  core::normalizeLog(out, C);
}

Voxel SemanticMap::voxel(std::size_t i, Horizon h) const {
  std::array<float, 256> lp;  // C < 256 (ClassId is 8 bits): no allocation per query
  logProbs(i, lp.data(), h);
  Voxel v;
  v.index = i;
  v.cell = core::unpackCell(keys_[i]);
  v.mean = means_[i];
  v.count = counts_[i];
  v.label = core::argmax(lp.data(), classes_);
  v.confidence = std::exp(lp[v.label]);
  v.entropy = core::entropyLog(lp.data(), classes_);
  return v;
}

std::optional<Voxel> SemanticMap::at(const Eigen::Vector3d& p, Horizon h) const {
  const Eigen::Vector3i cell = cellOf(p);
  if (!core::packableCell(cell)) return std::nullopt;
  const std::uint32_t i = index_.find(cell);
  if (i == VoxelIndex::kNone) return std::nullopt;
  return voxel(i, h);
}

std::vector<Voxel> SemanticMap::alongRay(const Eigen::Vector3d& from, const Eigen::Vector3d& to, Horizon h) const {
  // Amanatides-Woo: step through the cells the segment crosses, in order.
  std::vector<Voxel> out;
  Eigen::Vector3i cell = cellOf(from);
  const Eigen::Vector3i last = cellOf(to);
  const Eigen::Vector3d d = to - from;
  Eigen::Vector3i step;
  Eigen::Vector3d t_max, t_delta;
  for (int a = 0; a < 3; ++a) {
    step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
    const double boundary = (cell[a] + (step[a] > 0 ? 1 : 0)) * config_.voxel_size_m;
    t_max[a] = step[a] != 0 ? (boundary - from[a]) / d[a] : std::numeric_limits<double>::infinity();
    t_delta[a] = step[a] != 0 ? config_.voxel_size_m / std::abs(d[a]) : std::numeric_limits<double>::infinity();
  }
  const std::size_t max_steps = static_cast<std::size_t>((last - cell).cwiseAbs().sum()) + 1;
  for (std::size_t s = 0; s < max_steps; ++s) {
    if (core::packableCell(cell)) {
      const std::uint32_t i = index_.find(cell);
      if (i != VoxelIndex::kNone) out.push_back(voxel(i, h));
    }
    if (cell == last) break;
    int a = 0;
    if (t_max[1] < t_max[a]) a = 1;
    if (t_max[2] < t_max[a]) a = 2;
    cell[a] += step[a];
    t_max[a] += t_delta[a];
  }
  return out;
}

std::vector<Voxel> SemanticMap::inBox(const Eigen::Vector3d& min, const Eigen::Vector3d& max, Horizon h) const {
  std::vector<Voxel> out;
  if (!(min.array() <= max.array()).all()) return out;
  const Eigen::Vector3i c0 = cellOf(min), c1 = cellOf(max);
  const Eigen::Vector3d cells = (c1 - c0).cast<double>().array() + 1;
  auto inside = [&](const Eigen::Vector3i& c) {
    const Eigen::Vector3d centre = cellCenter(c);
    return (centre.array() >= min.array()).all() && (centre.array() <= max.array()).all();
  };
  if (cells.prod() < static_cast<double>(keys_.size())) {  // a small box: visit its cells
    for (int x = c0.x(); x <= c1.x(); ++x)
      for (int y = c0.y(); y <= c1.y(); ++y)
        for (int z = c0.z(); z <= c1.z(); ++z) {
          const Eigen::Vector3i c(x, y, z);
          if (!core::packableCell(c) || !inside(c)) continue;
          const std::uint32_t i = index_.find(c);
          if (i != VoxelIndex::kNone) out.push_back(voxel(i, h));
        }
  } else {  // a large one: visit the voxels
    for (std::size_t i = 0; i < keys_.size(); ++i) {
      if (inside(core::unpackCell(keys_[i]))) out.push_back(voxel(i, h));
    }
  }
  return out;
}

// --- persistence ---------------------------------------------------------------------
// Little-endian layout (the byte order of every host semfuse targets):
//   "SEMFMAP\n", u32 version, u32 classes, u32 horizon_scans, u8 horizon_mode,
//   f64 voxel_size_m, f64 crop_radius_m, u64 max_voxels, u64 voxels, u64 x 7 stats,
//   then per-voxel arrays: keys u64, means 3 x f32, counts u32, last_scan u32,
//   ring_head u8, ring_len u8, ring n x C f32, infinite C f32 (if kept),
//   and a CRC-32 (zlib) of everything before it.
namespace {

constexpr char kMagic[8] = {'S', 'E', 'M', 'F', 'M', 'A', 'P', '\n'};
constexpr std::uint32_t kVersion = 1;

template <typename T>
void put(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T>
void putArray(std::string& out, const std::vector<T>& v) {
  if (v.empty()) return;  // data() may be null
  out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

class Reader {
 public:
  Reader(const std::vector<char>& data, const std::filesystem::path& path) : data_(data), path_(path) {}
  template <typename T>
  T get(const char* what) {
    T v;
    need(sizeof v, what);
    std::memcpy(&v, data_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return v;
  }
  template <typename T>
  void getArray(std::vector<T>& v, std::size_t n, const char* what) {
    if (n > (data_.size() - pos_) / sizeof(T)) throw core::FileError(path_, std::string("truncated in ") + what);
    v.resize(n);
    if (n > 0) std::memcpy(v.data(), data_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
  }
  std::size_t pos() const { return pos_; }

 private:
  void need(std::size_t n, const char* what) {
    if (data_.size() - pos_ < n) throw core::FileError(path_, std::string("truncated in ") + what);
  }
  const std::vector<char>& data_;
  const std::filesystem::path& path_;
  std::size_t pos_ = 0;
};

std::uint32_t crc(const char* p, std::size_t n) {
  uLong c = crc32(0L, Z_NULL, 0);
  while (n > 0) {  // zlib takes uInt lengths
    const uInt chunk = static_cast<uInt>(std::min<std::size_t>(n, 1u << 30));
    c = crc32(c, reinterpret_cast<const Bytef*>(p), chunk);
    p += chunk;
    n -= chunk;
  }
  return static_cast<std::uint32_t>(c);
}

/// A reader past the magic of a file whose trailing CRC-32 matches; core::FileError else.
Reader checkedReader(const std::vector<char>& data, const std::filesystem::path& path) {
  if (data.size() < sizeof kMagic + 4 + 4) throw core::FileError(path, "truncated in the header");
  std::uint32_t stored;
  std::memcpy(&stored, data.data() + data.size() - 4, 4);
  if (crc(data.data(), data.size() - 4) != stored) throw core::FileError(path, "checksum mismatch: the file is corrupt or truncated");
  Reader r(data, path);
  r.get<std::array<char, 8>>("magic");
  return r;
}

void putStats(std::string& out, const MapStats& st) {
  for (std::uint64_t v : {static_cast<std::uint64_t>(st.scans), st.points_integrated, st.points_non_finite, st.points_out_of_range,
                          st.voxel_updates, st.voxels_cropped, st.voxels_evicted}) {
    put(out, v);
  }
}

MapStats getStats(Reader& r) {
  std::uint64_t s[7];
  for (auto& v : s) v = r.get<std::uint64_t>("stats");
  return {static_cast<std::size_t>(s[0]), s[1], s[2], s[3], s[4], s[5], s[6]};
}

/// A map of the file's configuration; a configuration the map refuses names the file.
SemanticMap mapFor(const SemanticMapConfig& cfg, std::uint32_t classes, const std::filesystem::path& path) {
  try {
    return SemanticMap(cfg, classes);
  } catch (const std::invalid_argument& e) {
    throw core::FileError(path, e.what());
  }
}

// The compact form (saveCompact): magic "SEMFMAPc", version u32, classes u32, horizon
// saved u8 (0 short, 1 infinite), voxel_size_m f64, voxels u64, stats 7 x u64, then per voxel
// keys u64, counts u16 (saturated), log-probabilities C x IEEE binary16, and the CRC-32.
// 10 + 2 C bytes a voxel: 40 at C = 15.
constexpr char kCompactMagic[8] = {'S', 'E', 'M', 'F', 'M', 'A', 'P', 'c'};
constexpr std::uint32_t kCompactVersion = 1;
/// The lowest log-probability kept: exp(-60) is far below any class's share that matters,
/// and binary16 holds it to 0.03 (its step at 32-64).
constexpr float kMinCompactLogProb = -60.0f;

/// float -> IEEE 754 binary16, round to nearest even (finite inputs in binary16's range).
std::uint16_t toHalf(float f) {
  std::uint32_t x;
  std::memcpy(&x, &f, 4);
  const std::uint32_t sign = (x >> 16) & 0x8000u;
  const int exp = static_cast<int>((x >> 23) & 0xFF) - 127 + 15;
  std::uint32_t mant = x & 0x7FFFFFu;
  if (exp >= 31) return static_cast<std::uint16_t>(sign | 0x7BFFu);  // clamp to the largest finite
  if (exp <= 0) {                                                    // subnormal or zero
    if (exp < -10) return static_cast<std::uint16_t>(sign);
    mant |= 0x800000u;
    const int shift = 14 - exp;
    std::uint32_t h = mant >> shift;
    const std::uint32_t rest = mant & ((1u << shift) - 1), half = 1u << (shift - 1);
    if (rest > half || (rest == half && (h & 1u))) ++h;
    return static_cast<std::uint16_t>(sign | h);
  }
  std::uint32_t h = (static_cast<std::uint32_t>(exp) << 10) | (mant >> 13);
  const std::uint32_t rest = mant & 0x1FFFu;
  if (rest > 0x1000u || (rest == 0x1000u && (h & 1u))) ++h;  // may carry into the exponent: still right
  return static_cast<std::uint16_t>(sign | std::min<std::uint32_t>(h, 0x7BFFu));
}

float fromHalf(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  const int exp = (h >> 10) & 0x1F;
  const std::uint32_t mant = h & 0x3FFu;
  float f;
  if (exp == 0) {
    f = std::ldexp(static_cast<float>(mant), -24);
  } else if (exp == 31) {
    f = mant ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity();
  } else {
    f = std::ldexp(static_cast<float>(mant | 0x400u), exp - 25);
  }
  return sign ? -f : f;
}

}  // namespace

void SemanticMap::saveCompact(const std::filesystem::path& path, Horizon h) const {
  std::string out(kCompactMagic, sizeof kCompactMagic);
  put(out, kCompactVersion);
  put(out, static_cast<std::uint32_t>(classes_));
  put(out, static_cast<std::uint8_t>(h == Horizon::kInfinite ? 1 : 0));
  put(out, config_.voxel_size_m);
  put(out, static_cast<std::uint64_t>(keys_.size()));
  putStats(out, stats_);
  putArray(out, keys_);
  std::vector<std::uint16_t> counts(keys_.size());
  for (std::size_t i = 0; i < counts.size(); ++i) counts[i] = static_cast<std::uint16_t>(std::min<std::uint32_t>(counts_[i], 0xFFFFu));
  putArray(out, counts);
  std::vector<float> lp(classes_);
  std::vector<std::uint16_t> halves(keys_.size() * classes_);
  for (std::size_t i = 0; i < keys_.size(); ++i) {
    logProbs(i, lp.data(), h);  // normalized (Eq. 13)
    for (std::size_t c = 0; c < classes_; ++c) halves[i * classes_ + c] = toHalf(std::max(lp[c], kMinCompactLogProb));
  }
  putArray(out, halves);
  put(out, crc(out.data(), out.size()));
  io::atomicWriteBytes(path, out.data(), out.size());
}

void SemanticMap::save(const std::filesystem::path& path) const {
  std::string out(kMagic, sizeof kMagic);
  put(out, kVersion);
  put(out, static_cast<std::uint32_t>(classes_));
  put(out, static_cast<std::uint32_t>(config_.horizon_scans));
  put(out, static_cast<std::uint8_t>(config_.horizon_mode));
  put(out, config_.voxel_size_m);
  put(out, config_.crop_radius_m);
  put(out, static_cast<std::uint64_t>(config_.max_voxels));
  put(out, static_cast<std::uint64_t>(keys_.size()));
  putStats(out, stats_);
  putArray(out, keys_);
  for (const auto& m : means_) out.append(reinterpret_cast<const char*>(m.data()), 3 * sizeof(float));
  putArray(out, counts_);
  putArray(out, last_scan_);
  putArray(out, ring_head_);
  putArray(out, ring_len_);
  putArray(out, ring_);
  putArray(out, infinite_);
  put(out, crc(out.data(), out.size()));
  io::atomicWriteBytes(path, out.data(), out.size());
}

SemanticMap SemanticMap::load(const std::filesystem::path& path) {
  const std::vector<char> data = io::readBinaryFile(path);
  if (data.size() >= sizeof kCompactMagic && std::memcmp(data.data(), kCompactMagic, sizeof kCompactMagic) == 0) return loadCompact(data, path);
  if (data.size() < sizeof kMagic || std::memcmp(data.data(), kMagic, sizeof kMagic) != 0) {
    throw core::FileError(path, "not a semfuse map (bad magic)");
  }
  Reader r = checkedReader(data, path);
  const auto version = r.get<std::uint32_t>("version");
  if (version != kVersion) {
    throw core::FileError(path, "map format version " + std::to_string(version) + ", this build reads " + std::to_string(kVersion));
  }
  SemanticMapConfig cfg;
  const auto classes = r.get<std::uint32_t>("classes");
  cfg.horizon_scans = r.get<std::uint32_t>("horizon_scans");
  const auto mode = r.get<std::uint8_t>("horizon_mode");
  if (mode > 1) throw core::FileError(path, "horizon_mode " + std::to_string(mode) + " is not drop (0) or fold (1)");
  cfg.horizon_mode = static_cast<HorizonMode>(mode);
  cfg.voxel_size_m = r.get<double>("voxel_size_m");
  cfg.crop_radius_m = r.get<double>("crop_radius_m");
  cfg.max_voxels = r.get<std::uint64_t>("max_voxels");
  SemanticMap map = mapFor(cfg, classes, path);
  const auto n = r.get<std::uint64_t>("voxels");
  map.stats_ = getStats(r);
  r.getArray(map.keys_, n, "keys");
  std::vector<float> means;
  r.getArray(means, 3 * n, "means");
  map.means_.resize(n);
  for (std::size_t i = 0; i < n; ++i) map.means_[i] = Eigen::Vector3f(means[3 * i], means[3 * i + 1], means[3 * i + 2]);
  r.getArray(map.counts_, n, "counts");
  r.getArray(map.last_scan_, n, "last_scan");
  r.getArray(map.ring_head_, n, "ring_head");
  r.getArray(map.ring_len_, n, "ring_len");
  r.getArray(map.ring_, n * map.ringSize() * classes, "ring");
  r.getArray(map.infinite_, map.hasInfinite() ? n * classes : 0, "infinite");
  if (r.pos() + 4 != data.size()) throw core::FileError(path, "unexpected bytes after the voxel arrays");
  for (std::size_t i = 0; i < n; ++i) {
    if (map.ring_len_[i] > map.ringSize() || (map.ringSize() > 0 && map.ring_head_[i] >= map.ringSize())) {
      throw core::FileError(path, "voxel " + std::to_string(i) + ": deque state out of range");
    }
    VoxelIndex::Entry& slot = map.index_.slot(core::unpackCell(map.keys_[i]));
    if (slot.voxel != VoxelIndex::kNone) throw core::FileError(path, "voxel " + std::to_string(i) + ": duplicate cell");
    slot.voxel = static_cast<std::uint32_t>(i);
  }
  return map;
}

SemanticMap SemanticMap::loadCompact(const std::vector<char>& data, const std::filesystem::path& path) {
  Reader r = checkedReader(data, path);
  const auto version = r.get<std::uint32_t>("version");
  if (version != kCompactVersion) {
    throw core::FileError(path, "compact map format version " + std::to_string(version) + ", this build reads " + std::to_string(kCompactVersion));
  }
  const auto classes = r.get<std::uint32_t>("classes");
  if (r.get<std::uint8_t>("horizon") > 1) throw core::FileError(path, "the saved horizon is neither short (0) nor infinite (1)");
  SemanticMapConfig cfg;
  cfg.horizon_scans = 0;  // the saved distribution is the whole estimate
  cfg.voxel_size_m = r.get<double>("voxel_size_m");
  SemanticMap map = mapFor(cfg, classes, path);
  const auto n = r.get<std::uint64_t>("voxels");
  map.stats_ = getStats(r);
  r.getArray(map.keys_, n, "keys");
  std::vector<std::uint16_t> counts, halves;
  r.getArray(counts, n, "counts");
  r.getArray(halves, n * classes, "log_probs");
  if (r.pos() + 4 != data.size()) throw core::FileError(path, "unexpected bytes after the voxel arrays");
  map.counts_.assign(counts.begin(), counts.end());
  map.last_scan_.assign(n, 0);
  map.ring_head_.assign(n, 0);
  map.ring_len_.assign(n, 0);
  map.infinite_.resize(halves.size());
  for (std::size_t k = 0; k < halves.size(); ++k) {
    map.infinite_[k] = fromHalf(halves[k]);
    if (!std::isfinite(map.infinite_[k])) throw core::FileError(path, "voxel " + std::to_string(k / classes) + ": a log-probability is not finite");
  }
  map.means_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3i cell = core::unpackCell(map.keys_[i]);
    map.means_[i] = map.cellCenter(cell).cast<float>();  // the compact form keeps no means
    VoxelIndex::Entry& slot = map.index_.slot(cell);
    if (slot.voxel != VoxelIndex::kNone) throw core::FileError(path, "voxel " + std::to_string(i) + ": duplicate cell");
    slot.voxel = static_cast<std::uint32_t>(i);
  }
  return map;
}

bool SemanticMap::identical(const SemanticMap& o) const {
  auto same = [](const auto& a, const auto& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
  };
  return classes_ == o.classes_ && config_.horizon_scans == o.config_.horizon_scans &&
         config_.horizon_mode == o.config_.horizon_mode && config_.voxel_size_m == o.config_.voxel_size_m &&
         same(keys_, o.keys_) && same(means_, o.means_) && same(counts_, o.counts_) && same(last_scan_, o.last_scan_) &&
         same(ring_head_, o.ring_head_) && same(ring_len_, o.ring_len_) && same(ring_, o.ring_) && same(infinite_, o.infinite_);
}

}  // namespace semfuse::mapping
