#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "semfuse/sim/random.hpp"
#include "semfuse/sim/sensors.hpp"

namespace semfuse::sim {

void LidarModel::validate() const {
  auto bad = [this](const std::string& f, const std::string& why) {
    throw std::invalid_argument("LidarModel '" + name + "'." + f + ": " + why);
  };
  if (columns < 16 || columns > 8192) bad("columns", "must be in [16, 8192]");
  if (beam_elevations_deg.size() < 2) bad("beam_elevations_deg", "needs at least two beams");
  for (std::size_t i = 1; i < beam_elevations_deg.size(); ++i) {
    if (!(beam_elevations_deg[i] < beam_elevations_deg[i - 1])) bad("beam_elevations_deg", "must decrease from the top beam");
  }
  if (!(rate_hz > 0 && rate_hz <= 50)) bad("rate_hz", "must be in (0, 50]");
  if (!(min_range_m >= 0 && max_range_m > min_range_m)) bad("min_range_m/max_range_m", "need 0 <= min < max");
  if (!(range_noise_m >= 0)) bad("range_noise_m", "must be >= 0");
  if (columns_per_block < 1 || columns % columns_per_block != 0) bad("columns_per_block", "must divide columns");
  if (!(remission_step >= 0 && remission_step < 1)) bad("remission_step", "must be in [0, 1)");
  if (!(mixed_pixel_probability >= 0 && mixed_pixel_probability <= 1)) bad("mixed_pixel_probability", "must be in [0, 1]");
  if (!(mixed_pixel_jump_m > 0)) bad("mixed_pixel_jump_m", "must be > 0");
  if (!(remission_incidence_weight >= 0 && remission_incidence_weight <= 1)) bad("remission_incidence_weight", "must be in [0, 1]");
  if (!(remission_zero_range_m >= 0)) bad("remission_zero_range_m", "must be >= 0 (0: off)");
  if (!(remission_zero_softness_m > 0)) bad("remission_zero_softness_m", "must be > 0");
}

LidarModel LidarModel::withRealism() const {
  LidarModel m = *this;
  m.mixed_pixel_probability = 0.5;
  if (m.response == IntensityResponse::kVelodyneRemission) {
    m.remission_step = 0.01;
    m.remission_incidence_weight = 0.2;
    // Fitted to the real KITTI object frames' scans by range alone (no labels): 24.1 % of the
    // returns at 30-40 m read 0, 65.3 % at 40-60 m (and 6.4 % at 20-30 m, 89.3 % beyond 60 m).
    m.remission_zero_range_m = 44.5;
    m.remission_zero_softness_m = 8.3;
  }
  return m;
}

geometry::SphericalProjectionConfig LidarModel::projection() const {
  return stream(geometry::SE3()).projection();
}

io::LidarStream LidarModel::stream(const geometry::SE3& T_B_S) const {
  io::LidarStream s;
  s.name = name;
  s.model = name;
  s.width = columns;
  s.height = static_cast<int>(beam_elevations_deg.size());
  s.rate_hz = rate_hz;
  for (double e : beam_elevations_deg) s.beam_elevations_rad.push_back(e * M_PI / 180.0);
  s.T_B_S = T_B_S;
  s.range_unit_m = 0.004;
  s.intensity_scale = intensity_scale;
  return s;
}

LidarModel LidarModel::os0_128(int columns) {
  LidarModel m;
  m.name = "os0-128";
  m.columns = columns;
  for (int i = 0; i < 128; ++i) m.beam_elevations_deg.push_back(45.0 - 90.0 * i / 127.0);
  m.max_range_m = 100.0;
  m.detection_range_m = 75.0;
  m.range_noise_m = 0.015;
  m.response = IntensityResponse::kOusterReflectivity;
  m.intensity_scale = 1.0;
  m.columns_per_block = columns / 32;
  return m;
}

LidarModel LidarModel::hdl64e() {
  LidarModel m;
  m.name = "hdl-64e";
  m.columns = 2048;
  for (int i = 0; i < 32; ++i) m.beam_elevations_deg.push_back(2.0 - (2.0 + 8.33) * i / 31.0);
  for (int i = 0; i < 32; ++i) m.beam_elevations_deg.push_back(-8.83 - (24.9 - 8.83) * i / 31.0);
  m.max_range_m = 120.0;
  m.detection_range_m = 80.0;
  m.range_noise_m = 0.02;
  m.response = IntensityResponse::kVelodyneRemission;
  m.intensity_scale = 0.001;
  m.columns_per_block = 64;
  return m;
}

namespace {

/// A smooth random field of unit variance over the world: standard normal values on the
/// corners of a lattice of `cell_m`, interpolated trilinearly. A linear blend of two corners
/// keeps E[(1-t)^2 + t^2] = 2/3 of the variance for t uniform, trilinear (2/3)^3, hence the
/// factor (3/2)^(3/2).
double smoothField(std::uint64_t seed, const Eigen::Vector3f& p, double cell_m) {
  const Eigen::Vector3d q = p.cast<double>() / cell_m;
  const Eigen::Vector3d f = q.array().floor();
  const Eigen::Vector3d t = q - f;
  const auto corner = [&](int dx, int dy, int dz) {
    const auto idx = [](double v, int d) { return static_cast<std::uint64_t>(static_cast<std::int64_t>(v) + d + (1 << 20)) & 0x1fffff; };
    return hashNormal(seed, (idx(f.x(), dx) << 42) | (idx(f.y(), dy) << 21) | idx(f.z(), dz));
  };
  double v = 0;
  for (int dz = 0; dz < 2; ++dz) {
    for (int dy = 0; dy < 2; ++dy) {
      for (int dx = 0; dx < 2; ++dx) {
        v += corner(dx, dy, dz) * (dx ? t.x() : 1 - t.x()) * (dy ? t.y() : 1 - t.y()) * (dz ? t.z() : 1 - t.z());
      }
    }
  }
  constexpr double kUnitVariance = 1.8371173070873836;  // (3/2)^(3/2)
  return v * kUnitVariance;
}

/// LidarModel::mixed_pixel_probability: at each depth edge between neighbouring columns of a
/// row, the farther return moves to a range between the two surfaces. Decided on the ranges
/// as cast (a copy), so that one mixed pixel does not make the next edge.
void mixPixelsAtEdges(const LidarModel& m, std::uint64_t seed, io::RangeScan& scan) {
  const std::vector<float> cast = scan.range_m;
  const std::vector<core::ClassId> cast_label = scan.label;
  const std::vector<std::uint32_t> cast_instance = scan.instance;
  const std::vector<std::uint16_t> cast_intensity = scan.intensity;
  const int W = scan.width, H = scan.height;
  const std::uint64_t mix_seed = seed ^ 0x165667b19e3779f9ull;
  for (int v = 0; v < H; ++v) {
    for (int c = 0; c < W; ++c) {
      const std::size_t a = static_cast<std::size_t>(v) * W + c, b = static_cast<std::size_t>(v) * W + (c + 1) % W;
      if (cast[a] <= 0 || cast[b] <= 0 || std::abs(cast[a] - cast[b]) <= m.mixed_pixel_jump_m) continue;
      if (hashUniform(mix_seed, 2 * a) >= m.mixed_pixel_probability) continue;
      const std::size_t far = cast[a] > cast[b] ? a : b, near = far == a ? b : a;
      const double u = hashUniform(mix_seed, 2 * a + 1);
      scan.range_m[far] = static_cast<float>(cast[near] + u * (cast[far] - cast[near]));
      if (u < 0.5) {
        scan.label[far] = cast_label[near];
        scan.instance[far] = cast_instance[near];
        scan.intensity[far] = cast_intensity[near];
      }
    }
  }
}

}  // namespace

LidarSimulator::LidarSimulator(LidarModel model) : model_(std::move(model)) {
  model_.validate();
  // Directions in L are the same every scan: pixel centres of Eq. (18) with the beam table,
  // column-major so that a packet of 16 rays holds neighbouring beams of one column.
  const geometry::SphericalProjection proj(model_.projection());
  const int W = model_.columns, H = static_cast<int>(model_.beam_elevations_deg.size());
  dir_L_.resize(static_cast<std::size_t>(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) dir_L_[static_cast<std::size_t>(u) * H + v] = proj.unproject(u, v, 1.0f);
}

io::RangeScan LidarSimulator::scan(RayCaster& caster, const geometry::Trajectory& T_W_B, const geometry::SE3& T_B_L,
                                   double t0_s, std::uint64_t seed) const {
  const LidarModel& m = model_;
  const std::vector<Eigen::Vector3f>& dir_L = dir_L_;
  const int W = m.columns, H = static_cast<int>(m.beam_elevations_deg.size());
  io::RangeScan scan;
  scan.width = W;
  scan.height = H;
  const std::size_t n = static_cast<std::size_t>(W) * H;
  scan.range_m.assign(n, 0.0f);
  scan.intensity.assign(n, 0);
  scan.label.assign(n, core::kUnknownClass);
  scan.instance.assign(n, 0);
  scan.column_time_s.resize(W);
  const int block = m.columns_per_block;
  std::vector<Ray>& rays = rays_;
  std::vector<RayHit>& hits = hits_;
  rays.resize(n);
  hits.resize(n);
  // Rays of every column from the sensor pose at that column's time (the rolling shutter).
  tbb::parallel_for(0, W, [&](int c) {
    const double t = t0_s + c / (W * m.rate_hz);
    scan.column_time_s[c] = t;
    const geometry::SE3 T_W_L = T_W_B.poseAt(t) * T_B_L;
    const Eigen::Matrix3f R = T_W_L.rotationMatrix().cast<float>();
    const Eigen::Vector3f o = T_W_L.translation().cast<float>();
    for (int v = 0; v < H; ++v) {
      Ray& r = rays[static_cast<std::size_t>(c) * H + v];
      r.origin_W = o;
      r.direction_W = R * dir_L[static_cast<std::size_t>(c) * H + v];
      r.t_max = static_cast<float>(m.max_range_m);
    }
  });
  // Dynamic objects: one pose per block of columns, at the block's middle (the time quantum).
  for (int c0 = 0; c0 < W; c0 += block) {
    caster.setTime(t0_s + (c0 + 0.5 * block) / (W * m.rate_hz));
    const std::size_t first = static_cast<std::size_t>(c0) * H;
    caster.intersect(rays.data() + first, hits.data() + first, static_cast<std::size_t>(block) * H);
  }
  const World& world = caster.world();
  const std::uint64_t field_seed = deriveSeed(world.seed, 23, 0);  // Material::remission_variation's patches
  tbb::parallel_for(0, W, [&](int c) {
    for (int v = 0; v < H; ++v) {
      const std::size_t ri = static_cast<std::size_t>(c) * H + v;
      const RayHit& h = hits[ri];
      if (!h.hit() || h.distance < m.min_range_m) continue;
      const std::size_t k = static_cast<std::size_t>(v) * W + c;
      const std::uint64_t key = static_cast<std::uint64_t>(k);
      const WorldObject* obj = world.object(h.instance_id);
      const double rho = obj->material.reflectivity;
      const double cos_i = std::clamp(static_cast<double>(-h.normal_W.dot(rays[ri].direction_W)), 0.0, 1.0);
      // Detection: the return's strength falls as rho / r^2 and with incidence (rough
      // surfaces scatter back more than Lambert's cosine), so the range at which it drops
      // out scales with sqrt(rho (0.35 + 0.65 cos)). Dark, grazing, far surfaces vanish.
      const double reach = m.detection_range_m * std::sqrt(std::max(rho * (0.35 + 0.65 * cos_i), 1e-4) / 0.8);
      const double p_return = 1.0 / (1.0 + std::exp((h.distance - reach) / m.detection_softness_m));
      if (hashUniform(seed, 3 * key) > p_return * (1.0 - m.random_dropout)) continue;
      const Material& mat = obj->material;
      // Glass: most of the beam passes a window and what it meets inside is not in the world.
      if (mat.window_transmission > 0 &&
          facadeWindowAt(mat, rays[ri].origin_W + h.distance * rays[ri].direction_W, h.normal_W) &&
          hashUniform(seed ^ 0x9e3779b97f4a7c15ull, key) < mat.window_transmission) {
        continue;
      }
      double range = h.distance + m.range_noise_m * hashNormal(seed, 3 * key + 1);
      // Foliage: the return comes from inside the crown, an exponential depth behind its hull.
      if (mat.penetration_m > 0) range -= mat.penetration_m * std::log(1.0 - hashUniform(seed ^ 0xc2b2ae3d27d4eb4full, key));
      if (range < m.min_range_m) continue;
      double intensity;
      const double noise = hashNormal(seed, 3 * key + 2);
      if (m.response == IntensityResponse::kOusterReflectivity) {
        intensity = 255.0 * rho * (0.6 + 0.4 * cos_i) * (1.0 + 0.05 * noise);
        intensity = std::clamp(std::round(intensity), 1.0, 255.0);
      } else {
        double r0 = mat.remission >= 0 ? mat.remission : std::pow(rho, 0.7);
        if (mat.remission_variation > 0) {
          // Log-normal about the surface's value: half the variance a patch field fixed in
          // the world (the same asphalt reads the same from every scan), half per return.
          const Eigen::Vector3f hit_W = rays[ri].origin_W + h.distance * rays[ri].direction_W;
          const double z = std::sqrt(0.5) * (smoothField(field_seed, hit_W, kRemissionPatchM) +
                                             hashNormal(seed ^ 0x632be59bd9b4e019ull, key));
          r0 *= std::exp(mat.remission_variation * z);
        }
        const double w = m.remission_incidence_weight;
        double rem = r0 * ((1.0 - w) + w * cos_i) * (1.0 - 0.3 * std::min(range / 60.0, 1.0)) + 0.03 * noise;
        double zero_share = mat.remission_zero_share;
        if (m.remission_zero_range_m > 0) {
          const double far = 1.0 / (1.0 + std::exp(-(range - m.remission_zero_range_m) / m.remission_zero_softness_m));
          zero_share = 1.0 - (1.0 - zero_share) * (1.0 - far);
        }
        if (zero_share > 0 && hashUniform(seed ^ 0x27d4eb2f165667c5ull, key) < zero_share) rem = 0;
        const double stepped = m.remission_step > 0 ? m.remission_step * std::round(rem / m.remission_step) : rem;
        intensity = std::round(std::clamp(stepped, 0.0, 1.0) / m.intensity_scale);
      }
      scan.range_m[k] = static_cast<float>(range);
      scan.intensity[k] = static_cast<std::uint16_t>(intensity);
      scan.label[k] = obj->class_id;
      scan.instance[k] = h.instance_id;
    }
  });
  if (m.mixed_pixel_probability > 0) mixPixelsAtEdges(m, seed, scan);
  return scan;
}

}  // namespace semfuse::sim
