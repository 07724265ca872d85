#include "semfuse/workflows/view.hpp"

#include <algorithm>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::workflows {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

std::vector<fs::path> filesEndingWith(const fs::path& dir, const std::string& tail) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && endsWith(e.path().filename().string(), tail)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

/// Clouds in time order as slider steps, each named after its file.
std::vector<eval::ViewerLayer> cloudLayers(const std::vector<fs::path>& files, const ViewOptions& o, const Feedback& feedback) {
  std::vector<eval::ViewerLayer> layers;
  for (std::size_t k = 0; k < files.size(); ++k) {
    feedback.step(k, files.size(), "reading clouds");
    layers.push_back(eval::viewerLayerFromCloud(io::readPly(files[k]), files[k].stem().string(), o.max_scan_points));
  }
  feedback.step(files.size(), files.size(), "reading clouds");
  std::stable_sort(layers.begin(), layers.end(), [](const auto& a, const auto& b) { return a.stamp_s < b.stamp_s; });
  return layers;
}

eval::ViewerLayer mapLayer(const fs::path& file, const core::LabelSpace& space) {
  const mapping::SemanticMap map = mapping::SemanticMap::load(file);
  if (map.numClasses() != space.size())
    throw core::FileError(file, "a map of " + std::to_string(map.numClasses()) + " classes, the label space " + space.name() +
                                    " has " + std::to_string(space.size()) + " (pass --labels)");
  return eval::viewerLayerFromMap(map);
}

}  // namespace

std::vector<eval::ViewerCamera> viewerCameras(const io::SequenceManifest& manifest) {
  std::vector<eval::ViewerCamera> cameras;
  for (const auto& c : manifest.cameras) {
    const auto& k = c.intrinsics;
    cameras.push_back({c.name, k.width, k.height, k.fx, k.fy, k.cx, k.cy, c.T_B_S});
  }
  return cameras;
}

void writeViewerCameras(const fs::path& path, const std::vector<eval::ViewerCamera>& cameras) {
  json all = json::array();
  for (const auto& c : cameras) {
    const Eigen::Vector3d& t = c.T_B_C.translation();
    const Eigen::Quaterniond& q = c.T_B_C.rotation();
    all.push_back({{"name", c.name}, {"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx},
                   {"cy", c.cy}, {"T_B_C", {{"t", {t.x(), t.y(), t.z()}}, {"q_xyzw", {q.x(), q.y(), q.z(), q.w()}}}}});
  }
  io::atomicWriteText(path, json{{"cameras", all}}.dump(2) + "\n");
}

std::vector<eval::ViewerCamera> readViewerCameras(const fs::path& path) {
  const json j = json::parse(io::readTextFile(path), nullptr, false);
  if (j.is_discarded() || !j.contains("cameras") || !j["cameras"].is_array())
    throw core::FileError(path, "not a cameras file: JSON with a 'cameras' array expected");
  std::vector<eval::ViewerCamera> cameras;
  for (std::size_t i = 0; i < j["cameras"].size(); ++i) {
    const json& c = j["cameras"][i];
    try {
      eval::ViewerCamera cam{c.at("name").get<std::string>(), c.at("width").get<int>(), c.at("height").get<int>(),
                             c.at("fx").get<double>(), c.at("fy").get<double>(), c.at("cx").get<double>(),
                             c.at("cy").get<double>(), {}};
      const auto t = c.at("T_B_C").at("t").get<std::vector<double>>();
      const auto q = c.at("T_B_C").at("q_xyzw").get<std::vector<double>>();
      if (t.size() != 3 || q.size() != 4) throw std::invalid_argument("T_B_C needs t[3] and q_xyzw[4]");
      if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0) || !(cam.fy > 0)) throw std::invalid_argument("bad intrinsics");
      cam.T_B_C = geometry::SE3(Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized(), Eigen::Vector3d(t[0], t[1], t[2]));
      cameras.push_back(std::move(cam));
    } catch (const std::exception& e) {
      throw core::FileError(path, "camera " + std::to_string(i) + ": " + e.what());
    }
  }
  return cameras;
}

eval::ViewerScene runScene(std::string title, std::optional<eval::ViewerLayer> map, std::vector<eval::ViewerLayer> scans,
                           const geometry::Trajectory& trajectory, std::vector<eval::ViewerCamera> cameras) {
  eval::ViewerScene scene;
  scene.title = std::move(title);
  scene.map = std::move(map);
  scene.scans = std::move(scans);
  scene.cameras = std::move(cameras);
  double last = -1e300;
  for (const auto& s : trajectory.samples()) {
    if (s.stamp_s - last < 0.05 && &s != &trajectory.samples().back()) continue;
    scene.trajectory.emplace_back(s.stamp_s, s.T_W_B);
    last = s.stamp_s;
  }
  for (auto& scan : scene.scans)
    if (!scan.T_W_B && trajectory.covers(scan.stamp_s)) scan.T_W_B = trajectory.poseAt(scan.stamp_s);
  return scene;
}

eval::ViewerScene viewScene(const fs::path& path, const core::LabelSpace& space, const ViewOptions& o, const Feedback& feedback) {
  const std::string title = o.title.empty() ? fs::absolute(path).lexically_normal().filename().string() : o.title;
  if (!fs::exists(path)) throw core::FileError(path, "no such file or folder");
  if (fs::is_regular_file(path)) {
    const std::string ext = path.extension().string();
    eval::ViewerScene scene;
    scene.title = title;
    if (ext == ".sfmap") {
      scene.map = mapLayer(path, space);
    } else if (ext == ".ply") {
      scene.scans.push_back(eval::viewerLayerFromCloud(io::readPly(path), "cloud", o.max_scan_points));
    } else {
      throw std::invalid_argument("semfuse view: " + path.string() + " is neither a map (.sfmap) nor a cloud (.ply)");
    }
    return scene;
  }
  // A run folder.
  const fs::path map_file = fs::exists(path / "map_compact.sfmap") ? path / "map_compact.sfmap" : path / "map.sfmap";
  if (fs::exists(map_file) || fs::is_directory(path / "clouds")) {
    std::optional<eval::ViewerLayer> map;
    if (fs::exists(map_file)) map = mapLayer(map_file, space);
    std::vector<eval::ViewerLayer> scans;
    if (fs::is_directory(path / "clouds")) scans = cloudLayers(filesEndingWith(path / "clouds", ".ply"), o, feedback);
    if (!map && scans.empty()) throw core::FileError(path, "a run folder with neither map.sfmap nor clouds/*.ply");
    geometry::Trajectory trajectory;
    if (fs::exists(path / kRunTrajectoryFile)) trajectory = io::readTumTrajectory(path / kRunTrajectoryFile);
    std::vector<eval::ViewerCamera> cameras;
    if (fs::exists(path / kRunCamerasFile)) cameras = readViewerCameras(path / kRunCamerasFile);
    return runScene(title, std::move(map), std::move(scans), trajectory, std::move(cameras));
  }
  // A KITTI frame's output (semfuse kitti-frame): the fused clouds, in the velodyne frame.
  const std::vector<fs::path> fused = filesEndingWith(path, "_cloud_fused.ply");
  if (!fused.empty()) {
    eval::ViewerScene scene;
    scene.title = title;
    scene.scans = cloudLayers(fused, o, feedback);
    return scene;
  }
  throw std::invalid_argument("semfuse view: " + path.string() +
                              " holds no map (map.sfmap, map_compact.sfmap), no clouds/ and no *_cloud_fused.ply");
}

std::vector<fs::path> writeView(const fs::path& path, const fs::path& out, const core::LabelSpace& space, const ViewOptions& o,
                                const Feedback& feedback) {
  return eval::writeViewer(out, viewScene(path, space, o, feedback), space);
}

}  // namespace semfuse::workflows
