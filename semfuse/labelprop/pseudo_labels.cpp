#include "semfuse/labelprop/pseudo_labels.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tsl/robin_map.h>

#include "semfuse/core/hash.hpp"

namespace semfuse::labelprop {

PseudoLabelStats& PseudoLabelStats::operator+=(const PseudoLabelStats& o) {
  points += o.points;
  labelled += o.labelled;
  no_voxel += o.no_voxel;
  low_confidence += o.low_confidence;
  return *this;
}

std::vector<core::ClassId> pseudoLabelsFromMap(const mapping::SemanticMap& map, const core::PointCloud& cloud_W,
                                               double min_confidence, mapping::Horizon horizon, PseudoLabelStats* stats) {
  if (!(min_confidence >= 0 && min_confidence <= 1)) throw std::invalid_argument("pseudo-labels: min_confidence must be in [0, 1]");
  std::vector<core::ClassId> out(cloud_W.size(), core::kUnknownClass);
  PseudoLabelStats st;
  st.points = cloud_W.size();
  for (std::size_t i = 0; i < cloud_W.size(); ++i) {
    const auto& p = cloud_W.positions[i];
    const auto v = p.allFinite() ? map.at(p.cast<double>(), horizon) : std::nullopt;
    if (!v) {
      ++st.no_voxel;
    } else if (v->confidence >= min_confidence) {
      out[i] = v->label;
      ++st.labelled;
    } else {
      ++st.low_confidence;
    }
  }
  if (stats) *stats += st;
  return out;
}

std::vector<core::ClassId> pseudoLabelsFromCloud(const core::PointCloud& cloud, double min_confidence, const std::vector<bool>* mask,
                                                 PseudoLabelStats* stats) {
  if (!(min_confidence > 0 && min_confidence <= 1)) throw std::invalid_argument("pseudo-labels: min_confidence must be in (0, 1]");
  if (!cloud.hasLogProbs()) throw std::invalid_argument("pseudo-labels: the cloud has no class distribution");
  if (mask && mask->size() != cloud.size()) throw std::invalid_argument("pseudo-labels: the mask does not match the cloud");
  const std::size_t C = cloud.numClasses();
  const float log_min = static_cast<float>(std::log(min_confidence));
  std::vector<core::ClassId> out(cloud.size(), core::kUnknownClass);
  PseudoLabelStats st;
  st.points = cloud.size();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (mask && !(*mask)[i]) {
      ++st.no_voxel;  // no observation of this point
      continue;
    }
    const float* lp = cloud.logProbs(i);
    const auto best = static_cast<std::size_t>(std::max_element(lp, lp + C) - lp);
    if (lp[best] >= log_min) {
      out[i] = static_cast<core::ClassId>(best);
      ++st.labelled;
    } else {
      ++st.low_confidence;
    }
  }
  if (stats) *stats += st;
  return out;
}

void GroundResetConfig::validate() const {
  const auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("GroundResetConfig." + f + ": " + why); };
  if (!(cell_m > 0)) bad("cell_m", "must be positive");
  if (!(inlier_m > 0)) bad("inlier_m", "must be positive");
  if (!(max_tilt_deg >= 0 && max_tilt_deg < 90)) bad("max_tilt_deg", "must be in [0, 90)");
  if (!(seed_band_m > 0)) bad("seed_band_m", "must be positive");
  if (iterations < 1) bad("iterations", "must be >= 1");
  if (min_points < 3) bad("min_points", "must be >= 3");
}

namespace {

/// splitmix64: a small, fast, well-mixed generator, identical on every platform.
struct SplitMix {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }
};

}  // namespace

GroundResetStats groundReset(const core::PointCloud& cloud, std::vector<core::ClassId>& labels, const core::LabelSpace& space,
                             const GroundResetConfig& cfg) {
  cfg.validate();
  if (labels.size() != cloud.size()) throw std::invalid_argument("groundReset: one label per point needed");
  GroundResetStats st;
  // The points of every cell.
  tsl::robin_map<std::uint64_t, std::vector<std::uint32_t>, core::MixHash> cells;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud.positions[i];
    if (!p.allFinite()) continue;
    const auto cx = static_cast<std::int64_t>(std::floor(p.x() / cfg.cell_m)), cy = static_cast<std::int64_t>(std::floor(p.y() / cfg.cell_m));
    const std::uint64_t key = (static_cast<std::uint64_t>(cx) << 32) ^ (static_cast<std::uint64_t>(cy) & 0xffffffffull);
    cells[key].push_back(static_cast<std::uint32_t>(i));
  }
  const float min_nz = static_cast<float>(std::cos(cfg.max_tilt_deg * M_PI / 180.0));
  std::vector<std::uint32_t> seeds;
  std::vector<float> z;
  for (const auto& [key, idx] : cells) {
    ++st.cells;
    if (idx.size() < cfg.min_points) continue;
    // The seed band: points near the cell's lowest ones (its 5th percentile of height, so
    // that a few points below the ground - noise, a ditch - do not set it).
    z.clear();
    for (const auto i : idx) z.push_back(cloud.positions[i].z());
    const std::size_t q = z.size() / 20;
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(q), z.end());
    const float band_top = z[q] + static_cast<float>(cfg.seed_band_m);
    seeds.clear();
    for (const auto i : idx) {
      if (cloud.positions[i].z() <= band_top) seeds.push_back(i);
    }
    if (seeds.size() < 3) continue;
    SplitMix rng{cfg.seed ^ core::MixHash{}(key)};
    Eigen::Vector3f best_n = Eigen::Vector3f::Zero();
    float best_d = 0;
    std::size_t best_inliers = 0;
    for (int it = 0; it < cfg.iterations; ++it) {
      const Eigen::Vector3f& a = cloud.positions[seeds[rng.below(seeds.size())]];
      const Eigen::Vector3f& b = cloud.positions[seeds[rng.below(seeds.size())]];
      const Eigen::Vector3f& c = cloud.positions[seeds[rng.below(seeds.size())]];
      Eigen::Vector3f n = (b - a).cross(c - a);
      const float len = n.norm();
      if (!(len > 1e-6f)) continue;  // repeated or collinear points
      n /= len;
      if (n.z() < 0) n = -n;
      if (n.z() < min_nz) continue;  // a wall or a slope too steep for ground
      const float d = -n.dot(a);
      std::size_t inliers = 0;
      for (const auto i : idx) inliers += std::abs(n.dot(cloud.positions[i]) + d) <= cfg.inlier_m ? 1 : 0;
      if (inliers > best_inliers) {
        best_inliers = inliers;
        best_n = n;
        best_d = d;
      }
    }
    if (best_inliers < 3) continue;
    ++st.cells_fitted;
    for (const auto i : idx) {
      if (std::abs(best_n.dot(cloud.positions[i]) + best_d) > cfg.inlier_m) continue;
      ++st.ground_points;
      core::ClassId& l = labels[i];
      if (l != core::kUnknownClass && !space.isGround(l)) {
        l = core::kUnknownClass;  // bled onto the ground at an object border
        ++st.reset;
      }
    }
  }
  return st;
}

}  // namespace semfuse::labelprop
