#include "semfuse/sim/ground_truth.hpp"

#include <tsl/robin_map.h>

#include "semfuse/sim/random.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "semfuse/core/hash.hpp"

namespace semfuse::sim {

GroundTruthVoxels voxelizeStaticWorld(const World& world, double voxel_size_m, std::size_t num_classes) {
  using Counts = std::array<std::uint32_t, 16>;
  tsl::robin_map<std::uint64_t, Counts, core::MixHash> cells;
  const double spacing = voxel_size_m / 3.0;
  const float inv = static_cast<float>(1.0 / voxel_size_m);
  for (const WorldObject& o : world.objects) {
    if (o.dynamic() || o.class_id >= num_classes) continue;
    const std::size_t cls = std::min<std::size_t>(o.class_id, 15);
    for (const auto& t : o.mesh.triangles) {
      // A grid along the two edges at the vertex opposite the longest edge, each at the
      // sample spacing: long, thin ground quads then cost samples in proportion to their
      // area, not to their longest edge squared.
      Eigen::Vector3f a = o.mesh.vertices[t[0]], b = o.mesh.vertices[t[1]], c = o.mesh.vertices[t[2]];
      // Faces lying on the ground and looking down (the bottoms of things standing there)
      // are no visible surface: they would steal the ground's voxels.
      if (std::max({a.z(), b.z(), c.z()}) < 1e-4f && (b - a).cross(c - a).z() < 0) continue;
      const float ab = (b - a).squaredNorm(), bc = (c - b).squaredNorm(), ca = (a - c).squaredNorm();
      if (ab >= bc && ab >= ca) std::swap(a, c);  // longest edge a-b: make c the corner
      else if (ca >= ab && ca >= bc) std::swap(a, b);
      const int nu = std::max(1, static_cast<int>(std::ceil((b - a).norm() / spacing)));
      const int nv = std::max(1, static_cast<int>(std::ceil((c - a).norm() / spacing)));
      // Samples at the centres of the grid cells, so that a face's far edge does not reach
      // into the next voxel.
      for (int i = 0; i < nu; ++i) {
        const float si = (i + 0.5f) / nu;
        for (int j = 0; j < nv && si + (j + 0.5f) / nv <= 1.0f + 1e-6f; ++j) {
          const Eigen::Vector3f p = a + (b - a) * si + (c - a) * ((j + 0.5f) / nv);
          const Eigen::Vector3i v((p * inv).array().floor().cast<int>());
          // A point exactly on the ground plane z = 0 belongs to the voxel below it, so that
          // the ground is one voxel layer and objects standing on it start one above.
          const Eigen::Vector3i key(v.x(), v.y(), p.z() == 0.0f ? -1 : v.z());
          auto it = cells.find(core::packCell(key));
          if (it == cells.end()) it = cells.emplace(core::packCell(key), Counts{}).first;
          ++it.value()[cls];
        }
      }
    }
  }
  std::vector<std::uint64_t> keys;
  keys.reserve(cells.size());
  for (const auto& kv : cells) keys.push_back(kv.first);
  std::sort(keys.begin(), keys.end());
  GroundTruthVoxels gt;
  gt.voxel_size_m = voxel_size_m;
  gt.index.reserve(keys.size());
  gt.label.reserve(keys.size());
  for (std::uint64_t k : keys) {
    const Counts& c = cells.at(k);
    gt.index.push_back(core::unpackCell(k));
    gt.label.push_back(static_cast<core::ClassId>(std::max_element(c.begin(), c.end()) - c.begin()));
  }
  return gt;
}

std::vector<TrackSample> dynamicTracks(const World& world, double duration_s, double rate_hz) {
  std::vector<TrackSample> out;
  const int n = static_cast<int>(std::floor(duration_s * rate_hz + 1e-9)) + 1;
  for (int k = 0; k < n; ++k) {
    const double t = k / rate_hz;
    for (const WorldObject& o : world.objects) {
      if (!o.dynamic()) continue;
      const geometry::SE3 T = world.objectPose(o, t);
      const Eigen::Vector3d x = T.rotation() * Eigen::Vector3d::UnitX();
      out.push_back({t, o.instance_id, o.class_id, T.translation(), std::atan2(x.y(), x.x())});
    }
  }
  return out;
}

}  // namespace semfuse::sim
