#pragma once
/// The synthetic world: surfaces with class, instance, appearance, LiDAR reflectivity and
/// temperature; static objects in the world frame W and dynamic ones moving along paths.

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/sim/mesh.hpp"

namespace semfuse::sim {

/// How a surface looks and what the sensors measure on it.
struct Material {
  core::Rgb color{128, 128, 128};
  enum class Pattern { kNoise, kFacade, kStripes };
  Pattern pattern = Pattern::kNoise;
  float texture_amplitude = 0.15f;  ///< relative brightness variation
  float texture_scale_m = 0.5f;     ///< feature size of the procedural texture
  float reflectivity = 0.3f;        ///< LiDAR reflectivity at its wavelength, 0..1
  /// Mean depth (exponential) at which a LiDAR return lands behind the surface: foliage,
  /// whose crown the beam enters before enough of it is scattered back. 0: a solid surface.
  float penetration_m = 0.0f;
  /// Share of the LiDAR rays that pass through a facade's windows (glass) and come back
  /// from nowhere the scan can see: lost returns. 0: windows return as the wall.
  float window_transmission = 0.0f;
  /// What a remission sensor (an HDL-64E) reads on the surface at normal incidence and near
  /// range; < 0: rho^0.7 of its reflectivity (the presets).
  float remission = -1.0f;
  /// Share of its returns whose remission reads 0: car paint mirrors most of the beam away
  /// and the weak diffuse echo falls below the sensor's remission floor.
  float remission_zero_share = 0.0f;
  /// Standard deviation of the log of the remission over the surface: worn wheel tracks,
  /// patched asphalt, wet and dry, paint and glass on a car. Half of its variance in patches
  /// (a smooth field of kRemissionPatchM cells, fixed in the world), half from return to
  /// return; the median stays `remission`. 0: every return reads the surface's one value.
  float remission_variation = 0.0f;
  float temperature_K = 293.0f;     ///< surface temperature in shade
  float sun_heating_K = 0.0f;       ///< extra temperature when facing the sun
};

/// Cell size of Material::remission_variation's patches.
inline constexpr double kRemissionPatchM = 2.0;

/// Whether a surface point of a kFacade material lies in one of its windows (one per 3 m
/// along the wall and 3.2 m storey, above the ground floor's first 0.8 m); walls only.
/// The camera draws them as glass, the LiDAR loses returns there (window_transmission).
bool facadeWindowAt(const Material& m, const Eigen::Vector3f& p, const Eigen::Vector3f& n);

/// A closed walking / driving route: the object moves along the polyline at constant speed,
/// facing its direction of travel.
struct MotionPath {
  std::vector<Eigen::Vector2d> waypoints;  ///< at least two; closed (last joins first)
  double speed_mps = 1.0;
  double start_offset_m = 0.0;  ///< distance along the route at t = 0
  double z_m = 0.0;
  double length() const;
  /// T_W_O at time t: position on the route and yaw along the current segment.
  geometry::SE3 poseAt(double t_s) const;
};

struct WorldObject {
  std::uint32_t instance_id = 0;  ///< unique, > 0 (0 = no object: sky, no return)
  core::ClassId class_id = core::kUnknownClass;
  std::string kind;               ///< "building", "car", "person", ... (for tracks and docs)
  Material material;
  TriangleMesh mesh;              ///< static: in W; dynamic: in the object's own frame O
  std::optional<MotionPath> motion;  ///< set for dynamic objects
  bool dynamic() const { return motion.has_value(); }
};

struct World {
  std::string name;
  std::uint64_t seed = 0;
  Eigen::AlignedBox2d bounds;                     ///< ground extent in W, metres
  Eigen::Vector3d sun_direction_W{0.3, 0.2, 0.93};  ///< unit vector towards the sun
  std::vector<double> street_x_m, street_y_m;     ///< centre lines of the street grid
  double road_width_m = 8.0;
  std::vector<WorldObject> objects;

  /// The object at `instance_id`, or nullptr.
  const WorldObject* object(std::uint32_t instance_id) const;
  /// T_W_O of an object at time t (identity for static objects, whose mesh is in W).
  geometry::SE3 objectPose(const WorldObject& o, double t_s) const;
  /// Triangle count over all objects.
  std::size_t triangleCount() const;
};

}  // namespace semfuse::sim
