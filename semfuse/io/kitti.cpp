#include "semfuse/io/kitti.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <limits>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

using core::FileError;

core::PointCloud readKittiBin(const std::filesystem::path& path) {
  const std::vector<char> bytes = readBinaryFile(path);
  if (bytes.size() % 16 != 0) {
    throw FileError(path, "size " + std::to_string(bytes.size()) +
                              " bytes is not a multiple of 16 (float32 x, y, z, reflectance); "
                              "truncated after byte " +
                              std::to_string(bytes.size() / 16 * 16));
  }
  const std::size_t n = bytes.size() / 16;
  core::PointCloud cloud;
  cloud.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    float v[4];
    std::memcpy(v, bytes.data() + 16 * i, 16);
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
      throw FileError(path, "point " + std::to_string(i) + " (byte offset " +
                                std::to_string(16 * i) + ") has a non-finite coordinate");
    }
    cloud.positions[i] = {v[0], v[1], v[2]};
    cloud.intensity[i] = v[3];
  }
  recoverRingsFromOrder(cloud, kKittiBeams);
  return cloud;
}

namespace {

/// `spread`: the 10th and 90th percentiles too (left 0 otherwise: reading a KITTI file needs
/// only the medians, and the two more selections a beam cost as much again).
std::vector<BeamElevation> beamElevationsOf(const core::PointCloud& cloud, const std::vector<std::uint16_t>& ring, int beams,
                                            bool spread) {
  std::vector<std::vector<float>> elevation(static_cast<std::size_t>(beams));
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    const float r = p.norm();
    if (r > 0) elevation[ring[i]].push_back(std::asin(p.z() / r));
  }
  std::vector<BeamElevation> table(elevation.size());
  for (std::size_t b = 0; b < elevation.size(); ++b) {
    std::vector<float>& e = elevation[b];
    table[b].points = e.size();
    if (e.empty()) continue;
    auto quantile = [&e](double q) {
      const auto k = std::min(static_cast<std::ptrdiff_t>(q * static_cast<double>(e.size())), static_cast<std::ptrdiff_t>(e.size()) - 1);
      std::nth_element(e.begin(), e.begin() + k, e.end());
      return static_cast<double>(e[static_cast<std::size_t>(k)]);
    };
    table[b].median_rad = quantile(0.5);
    if (!spread) continue;
    table[b].p10_rad = quantile(0.1);
    table[b].p90_rad = quantile(0.9);
  }
  return table;
}

}  // namespace

bool recoverRingsFromOrder(core::PointCloud& cloud, int beams) {
  const std::size_t n = cloud.size();
  if (beams < 2 || n < 8 * static_cast<std::size_t>(beams)) return false;
  std::vector<double> azimuth(n);
  for (std::size_t i = 0; i < n; ++i) azimuth[i] = std::atan2(cloud.positions[i].y(), cloud.positions[i].x());
  auto wrapped = [](double a) { return std::remainder(a, 2 * M_PI); };  // into [-pi, pi]
  std::size_t forward = 0;
  for (std::size_t i = 1; i < n; ++i) forward += wrapped(azimuth[i] - azimuth[i - 1]) > 0 ? 1 : 0;
  // The sweep's direction: KITTI's lasers turn counter-clockwise seen from above, a
  // simulated export clockwise; a file in another order has no clear direction.
  const double share = static_cast<double>(forward) / static_cast<double>(n - 1);
  if (share > 0.1 && share < 0.9) return false;
  const double direction = share >= 0.9 ? 1.0 : -1.0;
  constexpr double kFall = 20.0 * M_PI / 180.0;
  std::vector<std::uint16_t> ring(n, 0);
  int beam = 0;
  // Swept since the first point of the beam's crop, or of the whole turns: a turn's
  // remainder carries into the next beam, so that beams end where the turns do and the
  // noise at their ends does not drift the later ones.
  double swept = 0.0;
  for (std::size_t i = 1; i < n; ++i) {
    const double step = direction * wrapped(azimuth[i] - azimuth[i - 1]);
    swept += step;
    if (step < -kFall || swept >= 2 * M_PI) {
      if (++beam == beams) return false;
      swept = step < -kFall ? 0.0 : swept - 2 * M_PI;
    }
    ring[i] = static_cast<std::uint16_t>(beam);
  }
  if (beam + 1 != beams) return false;
  // Each beam's median elevation must lie below the one before.
  double above = std::numeric_limits<double>::infinity();
  for (const BeamElevation& e : beamElevationsOf(cloud, ring, beams, false)) {
    if (e.points == 0 || !(e.median_rad < above)) return false;
    above = e.median_rad;
  }
  cloud.ring = std::move(ring);
  return true;
}

std::vector<BeamElevation> beamElevations(const core::PointCloud& cloud) {
  if (!cloud.hasRings()) return {};
  const int beams = *std::max_element(cloud.ring.begin(), cloud.ring.end()) + 1;
  return beamElevationsOf(cloud, cloud.ring, beams, true);
}

void writeKittiBin(const std::filesystem::path& path, const core::PointCloud& cloud) {
  cloud.validate();
  std::vector<float> data(cloud.size() * 4);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    data[4 * i + 0] = cloud.positions[i].x();
    data[4 * i + 1] = cloud.positions[i].y();
    data[4 * i + 2] = cloud.positions[i].z();
    data[4 * i + 3] = cloud.intensity[i];
  }
  atomicWriteBytes(path, data.data(), data.size() * sizeof(float));
}

std::vector<KittiLabel> readKittiLabels(const std::filesystem::path& path,
                                        std::optional<std::size_t> expected_count) {
  const std::vector<char> bytes = readBinaryFile(path);
  if (bytes.size() % 4 != 0) {
    throw FileError(path, "size " + std::to_string(bytes.size()) +
                              " bytes is not a multiple of 4 (uint32 per point)");
  }
  const std::size_t n = bytes.size() / 4;
  if (expected_count && *expected_count != n) {
    throw FileError(path, "has " + std::to_string(n) + " labels for a scan of " +
                              std::to_string(*expected_count) + " points");
  }
  std::vector<KittiLabel> labels(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t raw;
    std::memcpy(&raw, bytes.data() + 4 * i, 4);
    labels[i] = KittiLabel::fromRaw(raw);
  }
  return labels;
}

void writeKittiLabels(const std::filesystem::path& path, const std::vector<KittiLabel>& labels) {
  std::vector<std::uint32_t> raw(labels.size());
  for (std::size_t i = 0; i < labels.size(); ++i) raw[i] = labels[i].raw();
  atomicWriteBytes(path, raw.data(), raw.size() * 4);
}

namespace {

/// Calls `f(line_no, tokens)` for every non-empty line.
template <typename F>
void forEachLine(const std::filesystem::path& path, F&& f) {
  std::istringstream in(readTextFile(path));
  std::string line;
  for (std::size_t line_no = 1; std::getline(in, line); ++line_no) {
    const auto tokens = splitWhitespace(line);
    if (!tokens.empty()) f(line_no, tokens);
  }
}

std::string formatNumbers(const std::vector<double>& v) {
  std::ostringstream ss;
  ss << std::setprecision(12) << std::scientific;
  for (std::size_t i = 0; i < v.size(); ++i) ss << (i ? " " : "") << v[i];
  return ss.str();
}

}  // namespace

std::vector<geometry::SE3> readKittiPoses(const std::filesystem::path& path) {
  std::vector<geometry::SE3> poses;
  forEachLine(path, [&](std::size_t line_no, const std::vector<std::string>& tok) {
    if (tok.size() != 12) {
      throw FileError(path, "line " + std::to_string(line_no) + ": " +
                                std::to_string(tok.size()) + " values, a pose needs 12");
    }
    Eigen::Matrix<double, 3, 4> m;
    for (std::size_t k = 0; k < 12; ++k) m(k / 4, k % 4) = parseDouble(tok[k], path, line_no, k);
    try {
      poses.push_back(geometry::SE3::fromMatrix(m));
    } catch (const std::invalid_argument& e) {
      throw FileError(path, "line " + std::to_string(line_no) + ": " + e.what());
    }
  });
  return poses;
}

void writeKittiPoses(const std::filesystem::path& path, const std::vector<geometry::SE3>& poses) {
  std::string text;
  for (const auto& T : poses) {
    const Eigen::Matrix<double, 3, 4> m = T.matrix3x4();
    std::vector<double> v;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) v.push_back(m(r, c));
    text += formatNumbers(v) + "\n";
  }
  atomicWriteText(path, text);
}

std::vector<double> readKittiTimes(const std::filesystem::path& path) {
  std::vector<double> stamps;
  forEachLine(path, [&](std::size_t line_no, const std::vector<std::string>& tok) {
    if (tok.size() != 1) {
      throw FileError(path, "line " + std::to_string(line_no) + ": expected one stamp");
    }
    const double t = parseDouble(tok[0], path, line_no, 0);
    if (!stamps.empty() && !(t > stamps.back())) {
      throw FileError(path, "line " + std::to_string(line_no) + ": stamp " + tok[0] +
                                " is not later than the previous one");
    }
    stamps.push_back(t);
  });
  return stamps;
}

void writeKittiTimes(const std::filesystem::path& path, const std::vector<double>& stamps_s) {
  std::ostringstream ss;
  ss << std::setprecision(6) << std::scientific;
  for (double t : stamps_s) ss << t << "\n";
  atomicWriteText(path, ss.str());
}

KittiCalib KittiCalib::read(const std::filesystem::path& path) {
  KittiCalib calib;
  calib.source_ = path.string();
  forEachLine(path, [&](std::size_t line_no, const std::vector<std::string>& tok) {
    std::string key = tok[0];
    if (key.size() < 2 || key.back() != ':') {
      throw FileError(path, "line " + std::to_string(line_no) + ": expected 'KEY: values', got '" +
                                tok[0] + "'");
    }
    key.pop_back();
    std::vector<double> values;
    for (std::size_t k = 1; k < tok.size(); ++k) {
      values.push_back(parseDouble(tok[k], path, line_no, k));
    }
    if (calib.has(key)) {
      throw FileError(path, "line " + std::to_string(line_no) + ": key '" + key + "' twice");
    }
    calib.set(key, std::move(values));
  });
  if (calib.order_.empty()) throw FileError(path, "no calibration entries");
  return calib;
}

void KittiCalib::write(const std::filesystem::path& path) const {
  std::string text;
  for (const auto& key : order_) text += key + ": " + formatNumbers(values_.at(key)) + "\n";
  atomicWriteText(path, text);
}

const std::vector<double>& KittiCalib::values(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) throw FileError(source_, "calibration key '" + key + "' missing");
  return it->second;
}

Eigen::Matrix<double, 3, 4> KittiCalib::matrix3x4(const std::string& key) const {
  const auto& v = values(key);
  if (v.size() != 12) {
    throw FileError(source_, "calibration key '" + key + "' has " + std::to_string(v.size()) +
                                 " values, a 3x4 matrix needs 12");
  }
  Eigen::Matrix<double, 3, 4> m;
  for (std::size_t k = 0; k < 12; ++k) m(k / 4, k % 4) = v[k];
  return m;
}

Eigen::Matrix3d KittiCalib::matrix3x3(const std::string& key) const {
  const auto& v = values(key);
  if (v.size() != 9) {
    throw FileError(source_, "calibration key '" + key + "' has " + std::to_string(v.size()) +
                                 " values, a 3x3 matrix needs 9");
  }
  Eigen::Matrix3d m;
  for (std::size_t k = 0; k < 9; ++k) m(k / 3, k % 3) = v[k];
  return m;
}

void KittiCalib::set(const std::string& key, std::vector<double> values) {
  if (!has(key)) order_.push_back(key);
  values_[key] = std::move(values);
}

Eigen::Matrix4d KittiCalib::veloToRectCam() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  const std::string key = has("Tr_velo_to_cam") ? "Tr_velo_to_cam" : "Tr";
  T.topRows<3>() = matrix3x4(key);
  if (has("R0_rect")) {
    Eigen::Matrix4d R = Eigen::Matrix4d::Identity();
    R.topLeftCorner<3, 3>() = matrix3x3("R0_rect");
    T = R * T;
  }
  return T;
}

bool KittiObject::contains(const Eigen::Vector3d& p) const {
  // Object frame: origin at the bottom centre, x along the length, y down, z along width.
  const Eigen::Vector3d d = p - location;
  const double c = std::cos(rotation_y), s = std::sin(rotation_y);
  const double x = c * d.x() - s * d.z();
  const double z = s * d.x() + c * d.z();
  const double h = dimensions_hwl[0], w = dimensions_hwl[1], l = dimensions_hwl[2];
  return std::abs(x) <= 0.5 * l && std::abs(z) <= 0.5 * w && d.y() <= 0 && d.y() >= -h;
}

std::vector<KittiObject> readKittiObjects(const std::filesystem::path& path) {
  std::vector<KittiObject> objects;
  forEachLine(path, [&](std::size_t line_no, const std::vector<std::string>& tok) {
    if (tok.size() != 15 && tok.size() != 16) {
      throw FileError(path, "line " + std::to_string(line_no) + ": " +
                                std::to_string(tok.size()) + " fields, expected 15 (or 16 with score)");
    }
    double v[16];
    for (std::size_t k = 1; k < tok.size(); ++k) v[k] = parseDouble(tok[k], path, line_no, k);
    KittiObject o;
    o.type = tok[0];
    o.truncated = v[1];
    if (!(v[2] >= -1 && v[2] <= 3 && v[2] == std::floor(v[2])))  // 0-3, DontCare's -1
      throw FileError(path, "line " + std::to_string(line_no) + ": occluded " + tok[2] + " is not -1, 0, 1, 2 or 3");
    o.occluded = static_cast<int>(v[2]);
    o.alpha = v[3];
    const std::string at = "line " + std::to_string(line_no) + ": box";
    o.box = {narrowToFloat(v[4], path, at), narrowToFloat(v[5], path, at), narrowToFloat(v[6], path, at),
             narrowToFloat(v[7], path, at)};
    if (!(o.box.x_max >= o.box.x_min && o.box.y_max >= o.box.y_min)) {
      throw FileError(path, "line " + std::to_string(line_no) + ": box has right < left or bottom < top");
    }
    o.dimensions_hwl = {v[8], v[9], v[10]};
    o.location = {v[11], v[12], v[13]};
    o.rotation_y = v[14];
    if (tok.size() == 16) o.score = v[15];
    objects.push_back(std::move(o));
  });
  return objects;
}

void writeKittiObjects(const std::filesystem::path& path, const std::vector<KittiObject>& objects) {
  std::ostringstream ss;
  ss << std::fixed << std::setprecision(2);
  for (const auto& o : objects) {
    ss << o.type << ' ' << o.truncated << ' ' << o.occluded << ' ' << o.alpha << ' '
       << o.box.x_min << ' ' << o.box.y_min << ' ' << o.box.x_max << ' ' << o.box.y_max << ' '
       << o.dimensions_hwl[0] << ' ' << o.dimensions_hwl[1] << ' ' << o.dimensions_hwl[2] << ' '
       << o.location[0] << ' ' << o.location[1] << ' ' << o.location[2] << ' ' << o.rotation_y;
    if (o.score) ss << ' ' << *o.score;
    ss << '\n';
  }
  atomicWriteText(path, ss.str());
}

}  // namespace semfuse::io
