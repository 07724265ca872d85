#pragma once
/// The 3D viewer: a page (three.js, viewer/viewer.js) that draws the semantic map, fused
/// clouds, the trajectory and the camera frusta, and works offline from file://. writeViewer
/// puts the page, three.js and the scene's data into one folder; the data are compact
/// binary layers (positions as quantised int16, labels and confidences as uint8) wrapped in
/// script files, since a browser refuses fetch() from file:// (docs/viewer.md).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::eval {

/// One layer of points: the map's voxels or one fused scan, in the world frame.
struct ViewerLayer {
  std::string name;  ///< its data file is data/<name>.js: letters, digits, '_' and '-'
  double stamp_s = 0.0;
  std::vector<Eigen::Vector3f> positions;
  std::vector<core::ClassId> labels;       ///< kUnknownClass: unknown
  std::vector<std::uint8_t> confidence;    ///< the label's probability, 0..255 for 0..1
  float point_size_m = 0.1f;               ///< drawn size of a point in metres
  std::size_t source_count = 0;            ///< points before subsampling
  std::size_t stride = 1;                  ///< every stride-th point was kept
  std::optional<geometry::SE3> T_W_B;      ///< the body's pose at the scan: its camera frusta
};

/// A camera whose frustum is drawn: a pinhole image of width x height, fixed on the body.
struct ViewerCamera {
  std::string name;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  geometry::SE3 T_B_C;
};

struct ViewerScene {
  std::string title = "semfuse";
  std::optional<ViewerLayer> map;
  std::vector<ViewerLayer> scans;  ///< the slider's steps, in time order
  std::vector<std::pair<double, geometry::SE3>> trajectory;  ///< body poses T_W_B by time
  std::vector<ViewerCamera> cameras;
};

/// The map's voxels at their cell centres (horizon h), each with its argmax and its
/// probability; the point size is the voxel size.
ViewerLayer viewerLayerFromMap(const mapping::SemanticMap& map, mapping::Horizon h = mapping::Horizon::kShort);

/// A cloud's points (already in the frame drawn), every stride-th where the cloud has more
/// than max_points, with the argmax of their log-probabilities (or their labels) and its
/// probability. Non-finite points are left out.
ViewerLayer viewerLayerFromCloud(const core::PointCloud& cloud, std::string name, std::size_t max_points = 65536);

/// True when this build carries three.js (the viewer's npm packages were installed when it
/// was configured: scripts/install-npm-deps.sh).
bool viewerAvailable();

/// Writes DIR/index.html, viewer.js, three.min.js (and its licence) and DIR/data/*.js, each
/// file atomically; returns the files written. Throws core::FileError where DIR cannot be
/// written, std::invalid_argument for an empty scene or a bad layer name, and
/// std::runtime_error when the build has no three.js (viewerAvailable()).
std::vector<std::filesystem::path> writeViewer(const std::filesystem::path& dir, const ViewerScene& scene,
                                               const core::LabelSpace& space);

}  // namespace semfuse::eval
