#pragma once
/// Late fusion of image semantics into a LiDAR point cloud (paper Sec. 3.3): every point,
/// at its own stamp, is moved into every camera at the camera's stamp through the
/// continuous trajectory (Eq. 1), projected with distortion, the image's class scores are
/// interpolated bilinearly and turned into a distribution (soft-max, Eq. 2), and fused with
/// the point's LiDAR distribution by Bayes' rule in log space (Eq. 3). Detections add a
/// Gaussian-weighted, maximum-entropy-completed distribution (Eq. 4).
/// Before detection fusion the points in a box are clustered (Eq. 5): only the cluster
/// gets the detection, and points outside it that carry the box's class are reset to their
/// LiDAR-only distribution.

#include <cmath>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/prob_image.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/geometry/trajectory.hpp"

namespace semfuse::fusion {

enum class FusionMode {
  kFused,       ///< LiDAR network and cameras (the paper's output)
  kCameraOnly,  ///< cameras alone, from a uniform prior (label propagation's source)
  kLidarOnly,   ///< the LiDAR network alone (cameras ignored)
};

/// One camera frame as fusion sees it. The pointers must outlive the call.
struct CameraObservation {
  const geometry::PinholeCamera* camera = nullptr;
  geometry::SE3 T_B_C;        ///< camera in the base frame
  double stamp_s = 0.0;       ///< the image's stamp t_c
  const core::ProbImage* scores = nullptr;  ///< class scores; null: detections only
  std::vector<core::Detection2D> detections;  ///< classes in the label space
};

/// How the points inside a detection box are chosen before detection fusion.
enum class BoxClustering {
  kNone,       ///< every point in the box (the naive variant: background bleeds in)
  kDepthBand,  ///< within depth_band_m of the seed's camera distance (the authors' earlier work)
  kEuclidean,  ///< Euclidean growth from the seed with tolerance Eq. (5) (the paper)
};

/// "fused", "camera-only", "lidar-only" and "euclidean", "depth-band", "none": the names in
/// configs and on the command line; parse* throw std::invalid_argument listing the choices.
const char* fusionModeName(FusionMode mode);
FusionMode parseFusionMode(const std::string& name);
const char* boxClusteringName(BoxClustering clustering);
BoxClustering parseBoxClustering(const std::string& name);

struct CloudFusionConfig {
  FusionMode mode = FusionMode::kFused;
  double min_depth_m = 0.3;  ///< points closer to a camera are not projected into it
  BoxClustering clustering = BoxClustering::kEuclidean;
  double seed_quantile = 0.25;   ///< the seed is the point at this quantile of camera distance
  double tolerance_scale = 1.5;  ///< s of Eq. (5)
  /// FoV_vert / Res_vert of Eq. (5): the LiDAR's angle between scan lines (OS0-128: pi/2/128).
  double lidar_line_spacing_rad = M_PI / 2 / 128;
  double depth_band_m = 1.0;     ///< kDepthBand: accepted distance beyond the seed's
  void validate() const;
};

/// Eq. (5): tau = s * d_seed * FoV_vert / Res_vert.
double clusterTolerance(const CloudFusionConfig& config, double seed_distance_m);

/// One point seen inside a box: its index, position in the camera frame and distance.
struct BoxPoint {
  std::size_t index;
  Eigen::Vector3d p_C;
};

/// The points of a box that belong to its object, by the configured clustering (indices
/// into `points`). One cluster per box, grown from the seed at the distance quantile.
std::vector<std::size_t> clusterBox(const std::vector<BoxPoint>& points, const CloudFusionConfig& config);

struct CloudFusionStats {
  std::size_t points = 0;
  std::size_t in_any_camera = 0;     ///< got at least one image observation
  std::size_t detection_updates = 0;  ///< point updates by a detection (cluster points)
  std::size_t detection_resets = 0;   ///< box points outside the cluster reset to LiDAR-only
  std::size_t outside_trajectory = 0;  ///< points whose stamp the trajectory does not cover: skipped
  std::size_t cameras_outside_trajectory = 0;  ///< camera frames likewise: skipped
  std::size_t non_finite = 0;          ///< points with a NaN or infinite coordinate: skipped
  std::size_t unknown_class_detections = 0;  ///< detections of a class outside the label space: skipped
};

/// Fuses in place: `cloud` holds points in the LiDAR frame L with per-point times and, for
/// kFused and kLidarOnly, the LiDAR network's log-probabilities (C per point). kCameraOnly
/// starts every point from the uniform distribution. `in_camera`, if given, is set per
/// point. Throws std::invalid_argument for a score image whose size does not match its
/// camera or whose channel count is not C, and for a mode that needs LiDAR probabilities
/// the cloud lacks. Points are processed in parallel blocks on the calling TBB arena (limit
/// it with tbb::global_control or a task_arena); the result does not depend on the thread
/// count.
CloudFusionStats fuseCloud(core::PointCloud& cloud, std::size_t num_classes,
                           const geometry::Trajectory& T_W_B, const geometry::SE3& T_B_L,
                           const std::vector<CameraObservation>& cameras, const CloudFusionConfig& config,
                           std::vector<bool>* in_camera = nullptr);

/// Camera-only fusion has no evidence outside the cameras (those points keep the uniform
/// distribution): their positions become NaN, so that a map integrating the cloud skips them.
void dropPointsOutsideCameras(core::PointCloud& cloud, const std::vector<bool>& in_camera);

/// Bilinear interpolation of the C scores at a continuous pixel (pixel centres at
/// integers); the pixel must lie inside the image.
void interpolateScores(const core::ProbImage& image, double u, double v, float* out);

/// The Bayes update of a log distribution `post` with a score vector of the given kind:
/// Eq. (2) (soft-max of logits; probabilities or log-probabilities as they are) and Eq. (3).
void bayesUpdateScores(core::ScoreKind kind, const float* scores, float* post, std::size_t n);

/// A score vector as log-probabilities: soft-max of logits (Eq. 2), log of probabilities,
/// or re-normalised log-probabilities.
void scoresToLogProbs(core::ScoreKind kind, const float* scores, float* out, std::size_t n);

/// The detection probability of Eq. (4)'s input: score times a Gaussian with its mean at
/// the box centre and sigma half the box width and height.
float detectionProbability(const core::Detection2D& d, double u, double v);

}  // namespace semfuse::fusion
