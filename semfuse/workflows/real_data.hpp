#pragma once
/// Real networks on real data (docs/perception.md): the image networks on a KITTI object
/// frame, fused into its Velodyne scan with the KITTI calibration (camera-only, or fused with
/// a LiDAR network) and scored per ground-truth box and class (`semfuse kitti-frame`); AGC
/// and the person detector on thermal images (`semfuse thermal-detect`); label propagation on
/// real data, camera-only pseudo-labels of KITTI frames' scans (`semfuse kitti-labelprop`).

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/labelprop/pseudo_labels.hpp"
#include "semfuse/perception/image_models.hpp"
#include "semfuse/workflows/feedback.hpp"

namespace semfuse::workflows {

struct KittiFrameOptions {
  std::string kitti;  ///< a KITTI object folder: image_2, velodyne, calib, label_2 (optional)
  std::string frame = "000008";
  /// Offline, no frame rate to keep: the widest segmenter, at the scale that makes objects
  /// as large as in its training images (image_scale below).
  std::string segmenter = "config/models/espnetv2_s2.0.yaml", detector = "config/models/fastestdet_tiled.yaml";
  std::string out;
  std::string lidar_model;  ///< a LiDAR network for the scan: fusion mode "fused" instead of camera-only
  /// The segmenter's input scale: "auto", perception::trainingMatchedImageScale of the colour
  /// camera's focal length in the calibration (KITTI's 721.5 px: 1.57) for a segmenter that
  /// scales its input (resize: scale; one that stretches or letterboxes keeps its config);
  /// "config", the model YAML's; or a number in (0, 8].
  std::string image_scale = "auto";
  /// s of Eq. (5). The paper's 1.5 is for the OS0-128's 0.7 degree line spacing; KITTI's
  /// HDL-64E has 0.42 degrees, and a car's points break up at its windows and along the
  /// sparser lower lines by more than 1.5 spacings (docs/perception.md: the sweep).
  double tolerance_scale = 6.0;
  fusion::BoxClustering clustering = fusion::BoxClustering::kEuclidean;
};

/// One ground-truth box of a scored class: the fused labels of the camera's points in it.
struct BoxScore {
  std::size_t index = 0;  ///< in label_2
  std::string type, cls;  ///< KITTI's type and the semfuse15 class it is scored as
  double distance_m = 0;
  std::size_t points = 0, labelled = 0;  ///< points in the box, and those labelled right
  bool detected = false;  ///< a detection of an accepted class overlaps the 2D box by IoU >= 0.5
};

struct BoxScores {
  std::map<std::string, std::pair<std::size_t, std::size_t>> classes;  ///< class -> (box points, labelled right)
  std::vector<BoxScore> boxes;
  std::size_t outside = 0, outside_car = 0;  ///< camera points outside every box and DontCare region, and those labelled car
  double outsideShare() const { return outside ? static_cast<double>(outside_car) / outside : 0.0; }
};

struct KittiFrameResult {
  double image_scale = 1;  ///< the segmenter's input scale used
  BoxScores scores;
  fusion::CloudFusionStats fusion;
  perception::ImageTiming segmentation, detection;
  std::string report_md;  ///< OUT/report.md (also metrics.json and the pictures)
  std::vector<std::filesystem::path> written;
};

/// Runs and scores one frame; writes OUT/{FRAME_fused*, FRAME_overlay.png,
/// FRAME_cloud_fused.ply, FRAME_cloud_labels.png, metrics.json, report.md}.
KittiFrameResult runKittiFrame(const KittiFrameOptions& options, const core::LabelSpace& space, const Feedback& feedback = {});

/// Label propagation on real data (paper Sec. 3.5 with one frame in place of a flight's map):
/// the image networks on each KITTI frame's colour image, fused camera-only into its scan;
/// a point's argmax becomes its pseudo-label where its fused probability is at least
/// min_confidence (the paper's 80 %), the ground reset clears object labels on the ground
/// plane, and the rest (the points outside the camera among them) stays unlabelled.
struct KittiPseudoLabelOptions {
  /// "FOLDER/FRAME" each: a KITTI object folder (image_2, velodyne, calib) and a frame name,
  /// e.g. ../shared/data/kitti_object_more/000001. Written in this order as scans 0, 1, ...
  std::vector<std::string> frames;
  /// ESPNetv2 s = 1.0 at its config's scale: what the committed real_labelprop_hdl64 was
  /// made with. kitti-frame's s = 2.0 at the training-matched scale gave no better network
  /// (docs/lidar.md).
  std::string segmenter = "config/models/espnetv2_s1.0.yaml", detector = "config/models/fastestdet_tiled.yaml";
  std::string image_scale = "config";  ///< as KittiFrameOptions::image_scale
  double min_confidence = 0.8;
  /// Self-training, a second round of Sec. 3.5 on the real frames: a LiDAR network (say the
  /// one fine-tuned on the camera-only labels) labels the points outside the camera, where
  /// its own probability reaches min_confidence; the camera's points keep their camera-only
  /// labels. Empty: camera-only, the points outside the camera stay unlabelled.
  std::string lidar_model;
  bool ground_reset = true;
  labelprop::GroundResetConfig ground;
  double tolerance_scale = 6.0;  ///< as KittiFrameOptions
  std::string out;               ///< a SemanticKITTI-layout dataset: OUT/sequences/00/...
  std::string sequence_id = "00";
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

struct KittiPseudoLabelFrame {
  std::string frame;  ///< as given
  std::size_t points = 0, in_camera = 0;
  labelprop::PseudoLabelStats labels;  ///< over the camera's points; labels.labelled: confident, before the ground reset
  labelprop::PseudoLabelStats outside;  ///< over the points outside the camera, by the LiDAR network (lidar_model only)
  /// ground.reset: confident labels cleared (labelled = labels.labelled + outside.labelled - ground.reset)
  labelprop::GroundResetStats ground;
  std::vector<std::size_t> class_points;  ///< pseudo-labelled points per class, after the ground reset
};

struct KittiPseudoLabelResult {
  std::vector<KittiPseudoLabelFrame> frames;
  std::string report_md;  ///< OUT/kitti_labelprop.md (also kitti_labelprop.json and OUT/pictures/)
};

KittiPseudoLabelResult pseudoLabelKittiFrames(const KittiPseudoLabelOptions& options, const core::LabelSpace& space,
                                              const Feedback& feedback = {});

struct ThermalDetections {
  std::string image;
  std::vector<core::Detection2D> detections;
  perception::ImageTiming timing;
  std::filesystem::path picture;  ///< the detections drawn on the AGC image
};

/// Thermal images (8-bit palette JPEG or PNG, read as grey and widened to 16 bit for the
/// AGC of the raw stream) through the detector; the pictures go to `out`.
std::vector<ThermalDetections> detectInThermalImages(const std::vector<std::string>& images, const std::string& detector_yaml,
                                                     const std::filesystem::path& out, const core::LabelSpace& space,
                                                     const Feedback& feedback = {});

}  // namespace semfuse::workflows
