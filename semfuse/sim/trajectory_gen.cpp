#include "semfuse/sim/trajectory_gen.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "semfuse/sim/random.hpp"

namespace semfuse::sim {

void FlightConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("FlightConfig." + f + ": " + why); };
  if (!(duration_s > 0 && duration_s <= kMaxTrajectoryDurationS)) bad("duration_s", "must be in (0, 86400]");
  if (!(rate_hz >= 10 && rate_hz <= 1000)) bad("rate_hz", "must be in [10, 1000]");
  if (!(min_altitude_m > 0 && max_altitude_m >= min_altitude_m)) bad("min_altitude_m/max_altitude_m", "need 0 < min <= max");
  if (!(max_speed_mps > 0 && max_speed_mps <= 30)) bad("max_speed_mps", "must be in (0, 30]");
}

void DriveConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("DriveConfig." + f + ": " + why); };
  if (!(duration_s > 0 && duration_s <= kMaxTrajectoryDurationS)) bad("duration_s", "must be in (0, 86400]");
  if (!(rate_hz >= 10 && rate_hz <= 1000)) bad("rate_hz", "must be in [10, 1000]");
  if (!(speed_mps > 0 && speed_mps <= 40)) bad("speed_mps", "must be in (0, 40]");
  if (!std::isfinite(lane_offset_m)) bad("lane_offset_m", "must be finite");
}

namespace {

using Eigen::Vector2d;

/// A random route over the street grid's crossings, long enough for `length_m`, offset
/// sideways by `offset_m` (right of travel). Without a grid: an ellipse around the centre.
std::vector<Vector2d> streetRoute(const World& w, double length_m, double offset_m, Rng& rng) {
  std::vector<Vector2d> pts;
  if (w.street_x_m.size() >= 2 && w.street_y_m.size() >= 2) {
    // Stay off the outermost streets so that the sensors see the world, not its edge.
    const int nx = static_cast<int>(w.street_x_m.size()), ny = static_cast<int>(w.street_y_m.size());
    const int lo_x = nx > 3 ? 1 : 0, hi_x = nx > 3 ? nx - 2 : nx - 1;
    const int lo_y = ny > 3 ? 1 : 0, hi_y = ny > 3 ? ny - 2 : ny - 1;
    int i = rng.integer(lo_x, hi_x), j = rng.integer(lo_y, hi_y), di = 1, dj = 0;
    pts.emplace_back(w.street_x_m[i], w.street_y_m[j]);
    double len = 0;
    auto inside = [&](int a, int b) { return a >= lo_x && a <= hi_x && b >= lo_y && b <= hi_y; };
    while (len < length_m + 50) {
      // Turn left or right now and then, never reverse unless at the edge of the grid.
      // The left turn of (di, dj) is (-dj, di), the right turn (dj, -di).
      const int side = rng.chance(0.5) ? 1 : -1;
      if (rng.chance(0.45) || !inside(i + di, j + dj)) {
        const int ldi = -dj * side, ldj = di * side;
        if (inside(i + ldi, j + ldj)) {
          di = ldi, dj = ldj;
        } else if (inside(i - ldi, j - ldj)) {
          di = -ldi, dj = -ldj;
        } else if (!inside(i + di, j + dj)) {
          di = -di, dj = -dj;
        }
      }
      i += di, j += dj;
      const Vector2d p(w.street_x_m[i], w.street_y_m[j]);
      len += (p - pts.back()).norm();
      pts.push_back(p);
    }
  } else {
    const Vector2d c = w.bounds.center();
    const double rx = 0.3 * w.bounds.sizes().x(), ry = 0.3 * w.bounds.sizes().y();
    const double circumference = M_PI * (rx + ry);
    const int n = static_cast<int>(std::ceil(length_m / circumference * 64)) + 65;
    const double phase = rng.uniform(0, 2 * M_PI);
    for (int k = 0; k < n; ++k) {
      const double a = phase + 2 * M_PI * k / 64.0;
      pts.emplace_back(c.x() + rx * std::cos(a), c.y() + ry * std::sin(a));
    }
  }
  // Offset to the right of travel on each straight segment: a corner goes to where the two
  // segments' offset lines meet (the miter), so that every straight keeps its lane; a U-turn
  // at the grid's edge crosses to the other lane there.
  if (pts.size() < 2) return pts;
  const auto right = [&](std::size_t k) {  // normal of segment k -> k + 1
    const Vector2d dir = (pts[k + 1] - pts[k]).normalized();
    return Vector2d(dir.y(), -dir.x());
  };
  std::vector<Vector2d> out;
  out.push_back(pts.front() + offset_m * right(0));
  for (std::size_t k = 1; k + 1 < pts.size(); ++k) {
    const Vector2d a = right(k - 1), b = right(k);
    const double d = 1.0 + a.dot(b);
    if (d > 1e-6) {
      out.push_back(pts[k] + offset_m * (a + b) / d);
    } else {
      out.push_back(pts[k] + offset_m * a);
      out.push_back(pts[k] + offset_m * b);
    }
  }
  out.push_back(pts.back() + offset_m * right(pts.size() - 2));
  return out;
}

/// Chaikin corner cutting: a smooth curve through the route's corners.
std::vector<Vector2d> smooth(std::vector<Vector2d> pts, int iterations) {
  for (int it = 0; it < iterations; ++it) {
    std::vector<Vector2d> next{pts.front()};
    for (std::size_t k = 0; k + 1 < pts.size(); ++k) {
      next.push_back(0.75 * pts[k] + 0.25 * pts[k + 1]);
      next.push_back(0.25 * pts[k] + 0.75 * pts[k + 1]);
    }
    next.push_back(pts.back());
    pts = std::move(next);
  }
  return pts;
}

/// Position and tangent at arc length s along a polyline.
std::pair<Vector2d, Vector2d> along(const std::vector<Vector2d>& pts, const std::vector<double>& cum, double s) {
  const auto it = std::upper_bound(cum.begin(), cum.end(), s);
  const std::size_t k = std::clamp<std::size_t>(static_cast<std::size_t>(it - cum.begin()), 1, pts.size() - 1);
  const double seg = cum[k] - cum[k - 1];
  const double a = seg > 0 ? std::clamp((s - cum[k - 1]) / seg, 0.0, 1.0) : 0.0;
  return {pts[k - 1] + a * (pts[k] - pts[k - 1]), (pts[k] - pts[k - 1]).normalized()};
}

struct Path {
  std::vector<Vector2d> pts;
  std::vector<double> cum;
};

Path makePath(const World& w, double length, double offset, Rng& rng, double corner_radius_m) {
  Path p;
  auto raw = streetRoute(w, length, offset, rng);
  // Densify the straight segments so that corner cutting rounds only near the corners.
  std::vector<Vector2d> dense;
  for (std::size_t k = 0; k + 1 < raw.size(); ++k) {
    const int n = std::max(1, static_cast<int>((raw[k + 1] - raw[k]).norm() / corner_radius_m));
    for (int s = 0; s < n; ++s) dense.push_back(raw[k] + (raw[k + 1] - raw[k]) * (static_cast<double>(s) / n));
  }
  dense.push_back(raw.back());
  p.pts = smooth(dense, 4);
  p.cum.push_back(0);
  for (std::size_t k = 1; k < p.pts.size(); ++k) p.cum.push_back(p.cum.back() + (p.pts[k] - p.pts[k - 1]).norm());
  return p;
}

}  // namespace

geometry::Trajectory generateFlight(const World& w, const FlightConfig& c) {
  c.validate();
  Rng rng(deriveSeed(c.seed, 11, w.seed));
  const double cruise = 0.9 * c.max_speed_mps;
  const Path path = makePath(w, cruise * c.duration_s, 0.0, rng, 6.0);
  const double alt_mid = 0.5 * (c.min_altitude_m + c.max_altitude_m), alt_amp = 0.5 * (c.max_altitude_m - c.min_altitude_m);
  const double alt_period = rng.uniform(18, 30), alt_phase = rng.uniform(0, 2 * M_PI);
  const double yaw_period = rng.uniform(8, 14), yaw_phase = rng.uniform(0, 2 * M_PI);
  geometry::Trajectory traj;
  const int n = static_cast<int>(std::round(c.duration_s * c.rate_hz)) + 1;
  double s = 0, prev_v = 0;
  Vector2d prev_tangent(1, 0);
  for (int k = 0; k < n; ++k) {
    const double t = k / c.rate_hz;
    const double v = cruise * std::min(1.0, t / 3.0 + 0.2);  // take-off ramp
    if (k > 0) s += v / c.rate_hz;
    const auto [xy, tangent] = along(path.pts, path.cum, s);
    const double z = alt_mid + alt_amp * std::sin(2 * M_PI * t / alt_period + alt_phase);
    const double course = std::atan2(tangent.y(), tangent.x());
    const double yaw = course + c.yaw_swing_rad * std::sin(2 * M_PI * t / yaw_period + yaw_phase);
    // A multicopter tilts into its acceleration: pitch forward with speed-up, roll into turns.
    const double a_long = k > 0 ? (v - prev_v) * c.rate_hz : 0.0;
    const double turn_rate = k > 0 ? std::atan2(prev_tangent.x() * tangent.y() - prev_tangent.y() * tangent.x(), prev_tangent.dot(tangent)) * c.rate_hz : 0.0;
    const double pitch = std::clamp(0.08 * v / c.max_speed_mps + a_long / 9.81, -0.3, 0.3);
    const double roll = std::clamp(-v * turn_rate / 9.81, -0.3, 0.3);
    traj.append(t, geometry::SE3::fromYawPitchRoll(yaw, pitch, roll, {xy.x(), xy.y(), z}));
    prev_v = v;
    prev_tangent = tangent;
  }
  return traj;
}

geometry::Trajectory generateDrive(const World& w, const DriveConfig& c) {
  c.validate();
  // The lane must lie on the road: a wider road (WorldConfig::road_width_m) gives room for
  // the outer lanes a real car drives in, and with them road on both sides of the sensor.
  if (!(std::abs(c.lane_offset_m) < 0.5 * w.road_width_m)) {
    char why[128];
    std::snprintf(why, sizeof why, "DriveConfig.lane_offset_m: %.2f m is off the %.1f m wide road", c.lane_offset_m, w.road_width_m);
    throw std::invalid_argument(why);
  }
  Rng rng(deriveSeed(c.seed, 13, w.seed));
  const Path path = makePath(w, c.speed_mps * c.duration_s, c.lane_offset_m, rng, 8.0);
  geometry::Trajectory traj;
  const int n = static_cast<int>(std::round(c.duration_s * c.rate_hz)) + 1;
  for (int k = 0; k < n; ++k) {
    const double t = k / c.rate_hz;
    const auto [xy, tangent] = along(path.pts, path.cum, c.speed_mps * t);
    traj.append(t, geometry::SE3::fromYawPitchRoll(std::atan2(tangent.y(), tangent.x()), 0, 0, {xy.x(), xy.y(), 0.0}));
  }
  return traj;
}

}  // namespace semfuse::sim
