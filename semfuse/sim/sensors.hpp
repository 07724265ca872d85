#pragma once
/// Sensor models of the simulator: spinning LiDARs (Ouster OS0-128, a Velodyne HDL-64E-like
/// source-domain sensor), RGB-D cameras (RealSense D455-like) and a thermal camera.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "semfuse/core/prob_image.hpp"
#include "semfuse/geometry/pinhole_camera.hpp"
#include "semfuse/geometry/trajectory.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/sim/raycaster.hpp"

namespace semfuse::sim {

/// How raw intensity follows from reflectivity rho, incidence cosine and range.
enum class IntensityResponse {
  /// Ouster "reflectivity": calibrated, nearly range independent, weak incidence
  /// dependence, 8-bit: I = 255 rho (0.6 + 0.4 cos) (1 + 5 % noise).
  kOusterReflectivity,
  /// Velodyne / KITTI remission in [0, 1]: I = r0 ((1 - w) + w cos) (1 - 0.3 min(r / 60, 1)) + noise,
  /// r0 = rho^0.7 or the material's remission, w = LidarModel::remission_incidence_weight,
  /// stored in thousandths: a different wavelength, gain curve and range falloff.
  kVelodyneRemission,
};

struct LidarModel {
  std::string name = "os0-128";
  int columns = 1024;
  std::vector<double> beam_elevations_deg;  ///< top beam first
  double rate_hz = 10.0;
  double min_range_m = 0.3;
  double max_range_m = 100.0;
  /// A target of reflectivity 0.8 at normal incidence returns with 50 % probability at this
  /// range; it scales with sqrt(rho (0.35 + 0.65 cos) / 0.8) (the 1/r^2 falloff).
  double detection_range_m = 75.0;
  double detection_softness_m = 3.0;
  double random_dropout = 0.002;  ///< returns lost at any range (multipath, noise)
  double range_noise_m = 0.015;   ///< 1-sigma
  IntensityResponse response = IntensityResponse::kOusterReflectivity;
  double intensity_scale = 1.0;   ///< physical intensity = stored value * scale
  int columns_per_block = 32;     ///< dynamic objects move once per block (time quantum)
  /// Steps of the stored remission (kVelodyneRemission): KITTI's HDL-64E files hold
  /// multiples of 0.01. 0: none beyond the storage's intensity_scale.
  double remission_step = 0.0;
  /// How much the remission follows the incidence cosine: r0 ((1 - w) + w cos). 1: Lambert
  /// (the presets); KITTI's remission varies far less (road at grazing incidence reads 0.25,
  /// walls 0.36: docs/lidar.md).
  double remission_incidence_weight = 1.0;
  /// Weak returns read 0 (kVelodyneRemission): the share of a surface's returns read as
  /// exactly 0 grows with range as 1 / (1 + exp(-(r - remission_zero_range_m) / remission_zero_softness_m)),
  /// on top of the material's own share (Material::remission_zero_share): 1 - (1 - p_material) (1 - p(r)).
  /// A real HDL-64E reads 0 on 1 % of its returns at 15-20 m, 24 % at 30-40 m, 65 % at 40-60 m
  /// (docs/lidar.md). 0: off.
  double remission_zero_range_m = 0.0;
  double remission_zero_softness_m = 8.3;
  /// Mixed pixels: where a beam's footprint straddles a depth edge (returns of neighbouring
  /// columns more than mixed_pixel_jump_m apart), the farther one comes back from a random
  /// range between the two surfaces with this probability (a single-return sensor averages
  /// the two echoes), labelled as the surface it lands nearer to. 0: off.
  double mixed_pixel_probability = 0.0;
  double mixed_pixel_jump_m = 0.5;

  void validate() const;
  /// The model with the sensor effects of a realistic simulation (WorldConfig::lidar_realism):
  /// mixed pixels at half the depth edges, and for a remission sensor KITTI's 0.01 steps, an
  /// incidence weight of 0.2 and half the returns read 0 at 44.5 m.
  LidarModel withRealism() const;
  geometry::SphericalProjectionConfig projection() const;
  io::LidarStream stream(const geometry::SE3& T_B_S) const;
  /// Ouster OS0-128: 128 beams evenly over +-45 deg, 512/1024/2048 columns, 10 Hz.
  static LidarModel os0_128(int columns = 1024);
  /// Velodyne HDL-64E-like (KITTI): 64 beams from +2 to -24.9 deg (upper block 1/3 deg,
  /// lower block 1/2 deg spacing), 2048 columns, remission response, 120 m.
  static LidarModel hdl64e();
};

/// Casts scans of a rolling LiDAR. Holds the beam directions of every pixel.
class LidarSimulator {
 public:
  explicit LidarSimulator(LidarModel model);
  const LidarModel& model() const { return model_; }
  /// One scan: column c is measured at t0 + c / (W rate) from the sensor pose at that
  /// instant, so that the scan is motion-distorted as a real one; dynamic objects move once
  /// per block of `columns_per_block` columns. Ground truth per pixel. Reuses the
  /// simulator's ray buffers: one scan at a time per simulator.
  io::RangeScan scan(RayCaster& caster, const geometry::Trajectory& T_W_B, const geometry::SE3& T_B_L,
                     double t0_s, std::uint64_t noise_seed) const;

 private:
  LidarModel model_;
  std::vector<Eigen::Vector3f> dir_L_;  ///< unit ray per pixel, column-major (u * H + v)
  mutable std::vector<Ray> rays_;
  mutable std::vector<RayHit> hits_;
};

struct CameraModel {
  std::string name = "rgb_front";
  using Kind = io::CameraKind;
  Kind kind = Kind::kRgbd;
  geometry::PinholeIntrinsics intrinsics;
  double rate_hz = 10.0;
  double depth_min_m = 0.4, depth_max_m = 20.0;
  /// Stereo depth: noise and quantisation live in disparity d = f B / z, so depth noise
  /// grows as z^2 / (f B) sigma_d and depth takes discrete values far away, as in a D455.
  double stereo_baseline_m = 0.095;
  double disparity_noise_px = 0.08;    ///< sigma of the subpixel disparity
  double disparity_step_px = 1.0 / 32; ///< subpixel resolution of the disparity search
  double rgb_noise = 0.5;              ///< 8-bit sigma per channel, after the ISP's denoising
  double thermal_noise_K = 0.05;      ///< NETD
  double thermal_unit_K = 0.01;       ///< raw = T / unit (centikelvin)

  void validate() const;
  io::CameraStream stream(const geometry::SE3& T_B_S) const;
  /// D455-like: 848 x 480, about 87 x 58 deg, mild distortion, depth up to 20 m.
  static CameraModel d455(const std::string& name);
  /// 640 x 512 thermal, about 50 deg horizontal FoV, 16-bit radiometric raw.
  static CameraModel thermal640(const std::string& name);
};

struct CameraFrame {
  double stamp_s = 0.0;
  cv::Mat rgb;          ///< 8UC3, BGR (RGB-D cameras)
  cv::Mat depth;        ///< 16UC1, depth_unit millimetres, 0 = no depth (RGB-D cameras)
  cv::Mat thermal;      ///< 16UC1 raw (thermal cameras)
  cv::Mat label;        ///< 8UC1 ground-truth class (sky where no surface)
  cv::Mat instance;     ///< 16UC1 ground-truth instance (0 = sky)
  std::vector<core::Detection2D> boxes;  ///< ground truth, with visible fraction
};

/// Renders camera frames (global shutter) with ground truth. Holds the per-pixel ray
/// directions, undistorted once.
class CameraRenderer {
 public:
  /// Boxes are made for the classes in `box_classes` with at least `min_box_pixels` visible.
  CameraRenderer(CameraModel model, geometry::SE3 T_B_C, core::ClassId sky_class,
                 std::vector<core::ClassId> box_classes, int min_box_pixels = 20);
  const CameraModel& model() const { return model_; }
  const geometry::SE3& T_B_C() const { return T_B_C_; }
  /// One frame at time t: the camera at T_W_B(t) T_B_C, the world as it is at t. Reuses
  /// the renderer's ray buffers: one render at a time per renderer.
  CameraFrame render(RayCaster& caster, const geometry::Trajectory& T_W_B, double t_s,
                     std::uint64_t noise_seed) const;

 private:
  void shadePixels(const RayCaster& caster, const std::vector<Ray>& rays,
                   const std::vector<RayHit>& hits, std::uint64_t seed, CameraFrame& f) const;
  std::vector<core::Detection2D> boxes(const World& world, const geometry::SE3& T_W_C, double t_s,
                                       const cv::Mat& instance) const;
  CameraModel model_;
  geometry::SE3 T_B_C_;
  geometry::PinholeCamera camera_;
  core::ClassId sky_class_;
  std::vector<core::ClassId> box_classes_;
  int min_box_pixels_;
  std::vector<Eigen::Vector3f> dir_C_;  ///< unit ray per pixel, row-major
  // Buffers kept between frames: allocating 2 x 11 MB a frame costs more in page faults
  // than the shading of it.
  mutable std::vector<Ray> rays_;
  mutable std::vector<RayHit> hits_;
};

}  // namespace semfuse::sim
