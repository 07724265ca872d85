#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "semfuse/sim/random.hpp"
#include "semfuse/sim/sensors.hpp"

namespace semfuse::sim {

void CameraModel::validate() const {
  intrinsics.validate();
  auto bad = [this](const std::string& f, const std::string& why) {
    throw std::invalid_argument("CameraModel '" + name + "'." + f + ": " + why);
  };
  if (!(rate_hz > 0 && rate_hz <= 100)) bad("rate_hz", "must be in (0, 100]");
  if (!(depth_min_m > 0 && depth_max_m > depth_min_m && depth_max_m < 65.0)) bad("depth_min_m/depth_max_m", "need 0 < min < max < 65 m");
  if (!(stereo_baseline_m > 0 && disparity_step_px > 0 && disparity_noise_px >= 0)) {
    bad("stereo_baseline_m/disparity_step_px/disparity_noise_px", "need positive baseline and step, noise >= 0");
  }
  if (!(thermal_unit_K > 0)) bad("thermal_unit_K", "must be positive");
}

io::CameraStream CameraModel::stream(const geometry::SE3& T_B_S) const {
  io::CameraStream s;
  s.name = name;
  s.kind = kind;
  s.intrinsics = intrinsics;
  s.rate_hz = rate_hz;
  s.T_B_S = T_B_S;
  s.depth_unit_m = 0.001;
  s.thermal_unit_K = thermal_unit_K;
  return s;
}

CameraModel CameraModel::d455(const std::string& name) {
  CameraModel m;
  m.name = name;
  m.kind = Kind::kRgbd;
  auto& k = m.intrinsics;
  k.width = 848;
  k.height = 480;
  k.fx = 424.0 / std::tan(43.5 * M_PI / 180);  // 87 deg horizontal
  k.fy = k.fx;
  k.cx = 423.5;
  k.cy = 239.5;
  k.k1 = -0.045;
  k.k2 = 0.035;
  k.p1 = 0.0004;
  k.p2 = -0.0003;
  return m;
}

CameraModel CameraModel::thermal640(const std::string& name) {
  CameraModel m;
  m.name = name;
  m.kind = Kind::kThermal;
  auto& k = m.intrinsics;
  k.width = 640;
  k.height = 512;
  k.fx = 320.0 / std::tan(25.0 * M_PI / 180);  // 50 deg horizontal
  k.fy = k.fx;
  k.cx = 319.5;
  k.cy = 255.5;
  return m;
}

CameraRenderer::CameraRenderer(CameraModel model, geometry::SE3 T_B_C, core::ClassId sky_class,
                               std::vector<core::ClassId> box_classes, int min_box_pixels)
    : model_(std::move(model)), T_B_C_(T_B_C), camera_(model_.intrinsics), sky_class_(sky_class),
      box_classes_(std::move(box_classes)), min_box_pixels_(min_box_pixels) {
  model_.validate();
  const int w = model_.intrinsics.width, h = model_.intrinsics.height;
  dir_C_.resize(static_cast<std::size_t>(w) * h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) dir_C_[static_cast<std::size_t>(v) * w + u] = camera_.unproject({u, v}).normalized().cast<float>();
}

namespace {

/// Albedo variation of a material at a surface point: value-noise texture, or a facade of
/// windows on walls.
float textureAt(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n, std::uint64_t seed, bool* window) {
  *window = facadeWindowAt(m, p, n);
  if (*window) return 0.0f;
  // Two octaves of 2D value noise on the plane the surface faces most (a cheap tri-planar
  // mapping: half the hashing of 3D noise, and no stretching on walls or roofs).
  const Eigen::Vector3f a = n.cwiseAbs();
  const float x = a.x() >= a.y() && a.x() >= a.z() ? p.y() : p.x();
  const float y = a.z() >= a.x() && a.z() >= a.y() ? p.y() : p.z();
  const float s = m.texture_scale_m;
  const float noise = 0.65f * valueNoise2(x / s, y / s, seed) + 0.35f * valueNoise2(x / (0.37f * s), y / (0.37f * s), seed + 1);
  return m.texture_amplitude * noise;
}

}  // namespace

void CameraRenderer::shadePixels(const RayCaster& caster, const std::vector<Ray>& rays, const std::vector<RayHit>& hits,
                                 std::uint64_t seed, CameraFrame& f) const {
  const World& world = caster.world();
  const int w = model_.intrinsics.width, h = model_.intrinsics.height;
  const bool rgbd = model_.kind == CameraModel::Kind::kRgbd;
  const Eigen::Vector3f sun = world.sun_direction_W.cast<float>();
  tbb::parallel_for(0, h, [&](int v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t k = static_cast<std::size_t>(v) * w + u;
      const RayHit& hit = hits[k];
      const Eigen::Vector3f& d = rays[k].direction_W;
      // Three unit-variance noise values from one hash: each the sum of two 10-bit uniforms
      // (a triangular distribution, sqrt(6) scales it to unit variance).
      const std::uint64_t hn = mix64(seed ^ mix64(static_cast<std::uint64_t>(k)));
      auto tri = [hn](int shift) {
        return ((static_cast<double>((hn >> shift) & 1023) + static_cast<double>((hn >> (shift + 10)) & 1023)) / 1023.0 - 1.0) *
               2.449489742783178;
      };
      const double n1 = tri(0), n2 = tri(20), n3 = tri(40);
      if (!hit.hit()) {
        const float e = std::clamp(std::asin(std::clamp(d.z(), -1.0f, 1.0f)) / 0.8f, 0.0f, 1.0f);
        f.label.at<std::uint8_t>(v, u) = sky_class_;
        if (rgbd) {  // BGR: pale at the horizon, deeper blue up high
          const float b = 232 - 22 * e, g = 214 - 64 * e, r = 198 - 88 * e;
          f.rgb.at<cv::Vec3b>(v, u) = cv::Vec3b(cv::saturate_cast<std::uint8_t>(b + model_.rgb_noise * n1),
                                                cv::saturate_cast<std::uint8_t>(g + model_.rgb_noise * n2),
                                                cv::saturate_cast<std::uint8_t>(r + model_.rgb_noise * n3));
        } else {
          const double T = 238.0 + 25.0 * (1.0 - e) + model_.thermal_noise_K * n1;
          f.thermal.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::lround(T / model_.thermal_unit_K));
        }
        continue;
      }
      const WorldObject& obj = *world.object(hit.instance_id);
      const Material& mat = obj.material;
      const Eigen::Vector3f p = rays[k].origin_W + hit.distance * d;
      const Eigen::Vector3f& n = hit.normal_W;
      f.label.at<std::uint8_t>(v, u) = obj.class_id;
      f.instance.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::min<std::uint32_t>(hit.instance_id, 65535));
      bool window = false;
      const float tex = textureAt(mat, p, n, world.seed + obj.instance_id, &window);
      const float sun_cos = std::max(0.0f, n.dot(sun));
      if (rgbd) {
        const float light = 0.38f + 0.62f * sun_cos;
        cv::Vec3f rgb = window ? cv::Vec3f(62, 72, 84) * (0.7f + 0.3f * sun_cos)
                               : cv::Vec3f(mat.color[0], mat.color[1], mat.color[2]) * ((1.0f + tex) * light);
        f.rgb.at<cv::Vec3b>(v, u) = cv::Vec3b(cv::saturate_cast<std::uint8_t>(rgb[2] + model_.rgb_noise * n1),
                                              cv::saturate_cast<std::uint8_t>(rgb[1] + model_.rgb_noise * n2),
                                              cv::saturate_cast<std::uint8_t>(rgb[0] + model_.rgb_noise * n3));
        const float z = hit.distance * dir_C_[k].z();  // depth along the optical axis
        const float cos_i = -n.dot(d);
        // Stereo depth: noise grows with z^2; no depth beyond range, at grazing angles and
        // on textureless, specular water.
        const bool valid = z >= model_.depth_min_m && z <= model_.depth_max_m && cos_i > 0.12f &&
                           !(mat.reflectivity < 0.05f && hashUniform(seed, 4 * k + 3) < 0.7);
        if (valid) {
          const double fb = model_.intrinsics.fx * model_.stereo_baseline_m;
          // Block matching correlates disparity errors over its window: a smooth noise field
          // (a few pixels across) plus a small independent part.
          const double field = 1.7 * valueNoise2(u / 4.0f, v / 4.0f, seed ^ 0x5bd1e995ull);
          const double d = fb / z + model_.disparity_noise_px * (0.98 * field + 0.2 * n3);
          const double dq = std::max(model_.disparity_step_px, std::round(d / model_.disparity_step_px) * model_.disparity_step_px);
          f.depth.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::clamp(std::lround(fb / dq / 0.001), 1L, 65535L));
        }
      } else {
        // Texture maps to +-0.25 K of surface variation; the sensor adds its NETD.
        const double T = mat.temperature_K + mat.sun_heating_K * sun_cos +
                         0.25 * tex / std::max(mat.texture_amplitude, 1e-3f) + model_.thermal_noise_K * n1;
        f.thermal.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::clamp(std::lround(T / model_.thermal_unit_K), 0L, 65535L));
      }
    }
  });
}

std::vector<core::Detection2D> CameraRenderer::boxes(const World& world, const geometry::SE3& T_W_C, double t_s,
                                                     const cv::Mat& instance) const {
  struct Extent {
    int count = 0, x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
  };
  std::vector<Extent> ext(world.objects.size() + 1);
  for (int v = 0; v < instance.rows; ++v) {
    const auto* row = instance.ptr<std::uint16_t>(v);
    for (int u = 0; u < instance.cols; ++u) {
      if (!row[u]) continue;
      Extent& e = ext[row[u]];
      ++e.count;
      e.x0 = std::min(e.x0, u), e.y0 = std::min(e.y0, v), e.x1 = std::max(e.x1, u), e.y1 = std::max(e.y1, v);
    }
  }
  const geometry::SE3 T_C_W = T_W_C.inverse();
  std::vector<core::Detection2D> out;
  for (std::size_t id = 1; id < ext.size(); ++id) {
    const Extent& e = ext[id];
    const WorldObject* obj = world.object(static_cast<std::uint32_t>(id));
    if (e.count < min_box_pixels_ || !obj ||
        std::find(box_classes_.begin(), box_classes_.end(), obj->class_id) == box_classes_.end()) {
      continue;
    }
    // Visible fraction: visible pixels over the area of the object's projected silhouette
    // (the convex hull of its projected vertices, a close bound for vehicles and persons).
    const geometry::SE3 T_C_O = T_C_W * world.objectPose(*obj, t_s);
    std::vector<cv::Point2f> px;
    for (const auto& vtx : obj->mesh.vertices) {
      if (auto uv = camera_.project((T_C_O * vtx).cast<double>(), 0.05)) px.emplace_back(uv->x(), uv->y());
    }
    float hull_area = static_cast<float>(e.count);
    if (px.size() >= 3) {
      std::vector<cv::Point2f> hull;
      cv::convexHull(px, hull);
      hull_area = std::max(hull_area, static_cast<float>(cv::contourArea(hull)));
    }
    core::Detection2D d;
    d.box = {static_cast<float>(e.x0), static_cast<float>(e.y0), static_cast<float>(e.x1 + 1), static_cast<float>(e.y1 + 1)};
    d.class_id = obj->class_id;
    d.score = 1.0f;
    d.instance = static_cast<std::uint32_t>(id);
    d.visible_fraction = std::min(1.0f, e.count / hull_area);
    out.push_back(d);
  }
  return out;
}

CameraFrame CameraRenderer::render(RayCaster& caster, const geometry::Trajectory& T_W_B, double t_s,
                                   std::uint64_t seed) const {
  const int w = model_.intrinsics.width, h = model_.intrinsics.height;
  caster.setTime(t_s);
  const geometry::SE3 T_W_C = T_W_B.poseAt(t_s) * T_B_C_;
  const Eigen::Matrix3f R = T_W_C.rotationMatrix().cast<float>();
  const Eigen::Vector3f o = T_W_C.translation().cast<float>();
  std::vector<Ray>& rays = rays_;
  rays.resize(dir_C_.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t k = r.begin(); k < r.end(); ++k) rays[k] = {o, R * dir_C_[k], 1e4f};
  });
  std::vector<RayHit>& hits = hits_;
  hits.resize(rays.size());
  caster.intersect(rays.data(), hits.data(), rays.size());
  CameraFrame f;
  f.stamp_s = t_s;
  f.label = cv::Mat(h, w, CV_8UC1, cv::Scalar(sky_class_));
  f.instance = cv::Mat::zeros(h, w, CV_16UC1);
  if (model_.kind == CameraModel::Kind::kRgbd) {
    f.rgb = cv::Mat(h, w, CV_8UC3);
    f.depth = cv::Mat::zeros(h, w, CV_16UC1);
  } else {
    f.thermal = cv::Mat(h, w, CV_16UC1);
  }
  shadePixels(caster, rays, hits, seed, f);
  f.boxes = boxes(caster.world(), T_W_C, t_s, f.instance);
  return f;
}

}  // namespace semfuse::sim
