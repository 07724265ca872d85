#pragma once
/// `semfuse view PATH --out DIR` and the reports' 3D view: the scene of a saved map
/// (.sfmap), a PLY cloud, a run folder (its map, fused clouds, trajectory and camera frusta)
/// or a KITTI frame's output folder (its fused cloud), written as an offline page
/// (eval/viewer.hpp).

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/eval/viewer.hpp"
#include "semfuse/geometry/trajectory.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/workflows/feedback.hpp"

namespace semfuse::workflows {

struct ViewOptions {
  std::string title;                  ///< empty: from the path
  std::size_t max_scan_points = 65536;  ///< a scan with more is drawn every k-th point
};

/// The files of a run folder the viewer reads besides the map and the clouds: the body's
/// poses at the scans (TUM) and the cameras (intrinsics and extrinsics, JSON).
inline constexpr const char* kRunTrajectoryFile = "trajectory.tum";
inline constexpr const char* kRunCamerasFile = "cameras.json";

/// The cameras of a sequence as the viewer draws them.
std::vector<eval::ViewerCamera> viewerCameras(const io::SequenceManifest& manifest);
void writeViewerCameras(const std::filesystem::path& path, const std::vector<eval::ViewerCamera>& cameras);
/// core::FileError naming the file and the camera at fault.
std::vector<eval::ViewerCamera> readViewerCameras(const std::filesystem::path& path);

/// A run's scene from its parts: the map layer (optional), the scan layers, the body poses
/// (thinned to 20 a second for the line) and the cameras.
eval::ViewerScene runScene(std::string title, std::optional<eval::ViewerLayer> map, std::vector<eval::ViewerLayer> scans,
                           const geometry::Trajectory& trajectory, std::vector<eval::ViewerCamera> cameras);

/// The scene of PATH, by what it is: a .sfmap, a .ply, a run folder (map_compact.sfmap or
/// map.sfmap, clouds/*.ply, trajectory.tum, cameras.json; all but one layer optional) or a
/// folder with *_cloud_fused.ply files (a KITTI frame's output). core::FileError for an
/// unreadable file, std::invalid_argument for a path that is none of these.
eval::ViewerScene viewScene(const std::filesystem::path& path, const core::LabelSpace& space, const ViewOptions& options = {},
                            const Feedback& feedback = {});

/// viewScene written into OUT (index.html and its files); returns the files written.
std::vector<std::filesystem::path> writeView(const std::filesystem::path& path, const std::filesystem::path& out,
                                             const core::LabelSpace& space, const ViewOptions& options = {},
                                             const Feedback& feedback = {});

}  // namespace semfuse::workflows
