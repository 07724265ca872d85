#include "semfuse/workflows/real_data.hpp"

#include <algorithm>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/kitti_export.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/thermal_agc.hpp"

namespace semfuse::workflows {

namespace fs = std::filesystem;

namespace {

cv::Mat readImageOrThrow(const fs::path& path, int flags) {
  if (!fs::is_regular_file(path)) throw core::FileError(path, "no such image");
  cv::Mat img = cv::imread(path.string(), flags);
  if (img.empty()) throw core::FileError(path, "not a readable image");
  return img;
}

std::string ms(double v) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << v << " ms";
  return s.str();
}

std::string timingLine(const perception::ImageTiming& t) {
  return "pre " + ms(t.preprocess_ms) + ", network " + ms(t.network_ms) + ", post " + ms(t.postprocess_ms);
}


/// The semfuse15 class a KITTI object type is scored as, and the labels that count as right
/// for it: a van is a car to Cityscapes-trained networks (and a truck would not be wrong), a
/// cyclist's box holds the bicycle and its rider, whom Cityscapes calls a rider (semfuse15:
/// person). Other types (Tram, Misc) are not scored; their points are in no "outside".
struct KittiClassRule {
  const char* type;
  const char* cls;
  std::vector<const char*> accepted;
};
const std::vector<KittiClassRule>& kittiClassRules() {
  static const std::vector<KittiClassRule> kRules = {{"Car", "car", {"car"}},
                                                     {"Van", "car", {"car", "truck"}},
                                                     {"Truck", "truck", {"truck"}},
                                                     {"Pedestrian", "person", {"person"}},
                                                     {"Person_sitting", "person", {"person"}},
                                                     {"Cyclist", "bicycle", {"bicycle", "person"}}};
  return kRules;
}

/// The fused labels of the camera's points inside each ground-truth 3D box, per box and per
/// class, and the share labelled car of the camera's points outside every box and outside
/// every DontCare region (KITTI's unlabelled objects, e.g. distant parked cars).
BoxScores scoreBoxes(const core::PointCloud& cloud, const std::vector<bool>& in_camera, const Eigen::Matrix4d& T_R_V,
                     const geometry::PinholeCamera& camera, const geometry::SE3& T_C_V, const std::vector<io::KittiObject>& objects,
                     const std::vector<core::Detection2D>& dets, const core::LabelSpace& space) {
  const std::vector<core::ClassId> pred = cloud.argmaxLabels();
  const core::ClassId car = space.id("car");
  BoxScores out;
  std::vector<const KittiClassRule*> rule(objects.size(), nullptr);
  std::vector<std::vector<core::ClassId>> accepted_ids(objects.size());  // each scored box's right labels
  for (std::size_t b = 0; b < objects.size(); ++b) {
    for (const auto& r : kittiClassRules()) {
      if (objects[b].type != r.type) continue;
      rule[b] = &r;
      for (const char* n : r.accepted) accepted_ids[b].push_back(space.id(n));
    }
  }
  const auto accepted = [&](std::size_t b, core::ClassId c) {
    return std::find(accepted_ids[b].begin(), accepted_ids[b].end(), c) != accepted_ids[b].end();
  };
  const bool any_dont_care = std::any_of(objects.begin(), objects.end(), [](const io::KittiObject& o) { return o.type == "DontCare"; });
  for (std::size_t b = 0; b < objects.size(); ++b) {
    if (!rule[b]) continue;
    const bool detected = std::any_of(dets.begin(), dets.end(), [&](const core::Detection2D& d) {
      return accepted(b, d.class_id) && d.box.iou(objects[b].box) >= 0.5f;
    });
    out.boxes.push_back({b, objects[b].type, rule[b]->cls, objects[b].location.norm(), 0, 0, detected});
    out.classes.emplace(rule[b]->cls, std::make_pair(0, 0));
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!in_camera[i]) continue;
    const Eigen::Vector3d p_R = (T_R_V * cloud.positions[i].cast<double>().homogeneous()).head<3>();
    bool inside = false;
    const auto uv = any_dont_care ? camera.project(T_C_V * cloud.positions[i].cast<double>()) : std::nullopt;
    std::size_t k = 0;  // index into out.boxes
    for (std::size_t b = 0; b < objects.size(); ++b) {
      const bool scored = rule[b] != nullptr;
      if (objects[b].type == "DontCare") {
        inside = inside || (uv && objects[b].box.contains(static_cast<float>(uv->x()), static_cast<float>(uv->y())));
        continue;
      }
      if (objects[b].contains(p_R)) {
        inside = true;
        if (scored) {
          const bool right = accepted(b, pred[i]);
          ++out.boxes[k].points;
          out.boxes[k].labelled += right;
          ++out.classes[rule[b]->cls].first;
          out.classes[rule[b]->cls].second += right;
        }
      }
      k += scored;
    }
    if (!inside) {
      ++out.outside;
      out.outside_car += pred[i] == car;
    }
  }
  return out;
}

/// The camera's points drawn over the image in the colours of their labels (unknown: not drawn).
cv::Mat drawCloudLabels(const cv::Mat& image, const core::PointCloud& cloud, const std::vector<core::ClassId>& pred,
                        const std::vector<bool>& in_camera, const geometry::PinholeCamera& camera, const geometry::SE3& T_C_V,
                        const core::LabelSpace& space) {
  cv::Mat picture = image * 0.6;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!in_camera[i] || pred[i] >= space.size()) continue;
    const auto uv = camera.project(T_C_V * cloud.positions[i].cast<double>());
    if (!uv) continue;
    const auto& c = space.info(pred[i]).color;
    cv::circle(picture, cv::Point(static_cast<int>(uv->x()), static_cast<int>(uv->y())), 2, cv::Scalar(c[2], c[1], c[0]), cv::FILLED);
  }
  return picture;
}

/// The frame's report: what ran, the fusion, and the scores per class and per box.
std::string kittiReport(const KittiFrameOptions& o, const KittiFrameResult& r, const std::string& segmenter, std::size_t detections) {
  const BoxScores& bs = r.scores;
  const fusion::CloudFusionStats& fst = r.fusion;
  const bool lidar = !o.lidar_model.empty();
  std::ostringstream md;
  md << std::fixed << std::setprecision(1);
  md << "# KITTI frame " << o.frame << ": real networks fused into the scan\n\n"
     << "- segmentation: `" << o.segmenter << "`, " << segmenter << ", image scale " << std::setprecision(3) << r.image_scale
     << std::setprecision(1) << " (" << o.image_scale << "); " << timingLine(r.segmentation) << "\n"
     << "- detection: `" << o.detector << "`, " << detections << " boxes; " << timingLine(r.detection) << "\n"
     << "- cloud fusion, " << (lidar ? "fused with the LiDAR network `" + o.lidar_model + "`" : std::string("camera-only (no LiDAR network given)"))
     << ", box clustering " << fusion::boxClusteringName(o.clustering) << " with s = " << o.tolerance_scale << ": " << fst.in_any_camera << " of " << fst.points
     << " points in the camera, " << fst.detection_updates << " updated by a detection\n"
     << "- points in the camera outside every box (and outside KITTI's DontCare regions) labelled car: " << 100 * bs.outsideShare() << " % ("
     << bs.outside_car << " of " << bs.outside << ")\n\n"
     << "| class | box points | labelled | share |\n|---|---|---|---|\n";
  for (const auto& [name, c] : bs.classes) {
    md << "| " << name << " | " << c.first << " | " << c.second << " | " << (c.first ? 100.0 * c.second / c.first : 0.0) << " % |\n";
  }
  md << "\n| box | KITTI type | class | distance | points | labelled | detected (IoU >= 0.5) |\n|---|---|---|---|---|---|---|\n";
  for (const auto& b : bs.boxes) {
    md << "| " << b.index << " | " << b.type << " | " << b.cls << " | " << b.distance_m << " m | " << b.points << " | "
       << (b.points ? 100.0 * b.labelled / b.points : 0.0) << " % | " << (b.detected ? "yes" : "no") << " |\n";
  }
  md << "\n![overlay](" << o.frame << "_overlay.png)\n\n![cloud labels](" << o.frame << "_cloud_labels.png)\n";
  return md.str();
}

/// The frame's metrics.json.
nlohmann::ordered_json kittiMetrics(const KittiFrameOptions& o, const KittiFrameResult& r, std::size_t detections) {
  const BoxScores& bs = r.scores;
  const perception::ImageTiming &seg_t = r.segmentation, &det_t = r.detection;
  nlohmann::ordered_json classes = nlohmann::ordered_json::object(), boxes = nlohmann::ordered_json::array();
  for (const auto& [name, c] : bs.classes) classes[name] = {{"box_points", c.first}, {"labelled", c.second}};
  for (const auto& b : bs.boxes) {
    boxes.push_back({{"class", b.cls}, {"kitti_type", b.type}, {"distance_m", b.distance_m}, {"points", b.points}, {"labelled", b.labelled},
                     {"detected", b.detected}});
  }
  return {{"frame", o.frame},
                              {"segmenter", o.segmenter},
                              {"image_scale", r.image_scale},
                              {"detector", o.detector},
                              {"detections", detections},
                              {"points", r.fusion.points},
                              {"points_in_camera", r.fusion.in_any_camera},
                              {"lidar_model", o.lidar_model},
                              {"classes", classes},
                              {"boxes", boxes},
                              {"outside_points", bs.outside},
                              {"outside_labelled_car", bs.outsideShare()},
                              {"timing_ms", {{"segmentation", {seg_t.preprocess_ms, seg_t.network_ms, seg_t.postprocess_ms}},
                                             {"detection", {det_t.preprocess_ms, det_t.network_ms, det_t.postprocess_ms}}}}};
}

/// A frame's image, scan and calibration are there (before the networks load, and before
/// anything is written); else core::FileError naming the missing file.
void requireKittiFrameFiles(const fs::path& root, const std::string& frame) {
  const std::pair<fs::path, const char*> files[] = {{root / "image_2" / (frame + ".png"), "no such image"},
                                                    {root / "velodyne" / (frame + ".bin"), "no such scan"},
                                                    {root / "calib" / (frame + ".txt"), "no such calibration"}};
  for (const auto& [file, what] : files) {
    if (!fs::is_regular_file(file)) throw core::FileError(file, what);
  }
}

/// One KITTI object frame with the image networks' output fused into its scan (camera-only,
/// or fused with a LiDAR network): what kitti-frame scores and the pseudo-labeller labels.
struct FusedKittiFrame {
  cv::Mat image;
  core::PointCloud cloud;  ///< in the Velodyne frame, with the fused distributions
  std::vector<bool> in_camera;
  std::vector<io::KittiObject> objects;  ///< label_2, empty where the frame has none
  Eigen::Matrix4d T_R_V;                 ///< Velodyne to the rectified camera-0 frame
  geometry::SE3 T_C_V;                   ///< Velodyne to the left colour camera
  std::optional<geometry::PinholeCamera> camera;
  double image_scale = 1;  ///< the segmenter's input scale used
  core::ProbImage scores;
  std::vector<core::Detection2D> dets;
  perception::ImageTiming segmentation, detection;
  fusion::CloudFusionStats fusion;
};

/// The segmenter's input scale for KittiFrameOptions::image_scale ("auto", "config" or a
/// number) and the colour camera's focal length; std::nullopt: the config's. "auto" applies
/// to a segmenter that scales its input (resize: scale) and leaves one that stretches or
/// letterboxes to a fixed size (ENet) as its config says.
std::optional<double> chooseImageScale(const std::string& choice, double focal_px, const perception::ImageInputConfig& input) {
  if (choice == "config") return std::nullopt;
  if (choice == "auto") {
    if (input.resize != perception::ResizeMode::kScale) return std::nullopt;
    return perception::trainingMatchedImageScale(focal_px);
  }
  const std::optional<double> v = io::parseWholeDouble(choice);
  if (!v || !(*v > 0 && *v <= 8)) throw std::invalid_argument("image_scale '" + choice + "' is not auto, config or a number in (0, 8]");
  return *v;
}

FusedKittiFrame fuseKittiFrame(const fs::path& root, const std::string& frame, const perception::ImageSegmenter& segmenter,
                               const perception::ObjectDetector& detector, const perception::LidarSegmenter* lidar,
                               double tolerance_scale, fusion::BoxClustering clustering, std::size_t classes,
                               const std::string& image_scale = "config") {
  FusedKittiFrame f;
  f.image = readImageOrThrow(root / "image_2" / (frame + ".png"), cv::IMREAD_COLOR);
  f.cloud = io::readKittiBin(root / "velodyne" / (frame + ".bin"));
  const io::KittiCalib calib = io::KittiCalib::read(root / "calib" / (frame + ".txt"));
  const fs::path label_file = root / "label_2" / (frame + ".txt");
  if (fs::exists(label_file)) f.objects = io::readKittiObjects(label_file);
  // The left colour camera: P2 = K [I | t] in the rectified frame of camera 0, so
  // T_C2_V = [I | t] * R0_rect * Tr_velo_to_cam. The base frame is the Velodyne's.
  const Eigen::Matrix<double, 3, 4> P2 = calib.matrix3x4("P2");

  const std::optional<double> scale = chooseImageScale(image_scale, P2(0, 0), segmenter.config().input);
  f.image_scale = scale ? *scale : segmenter.config().input.image_scale;
  f.scores = segmenter.segment(f.image, &f.segmentation, scale);
  f.dets = detector.detect(f.image, &f.detection);

  geometry::PinholeIntrinsics k;
  k.width = f.image.cols;
  k.height = f.image.rows;
  k.fx = P2(0, 0), k.fy = P2(1, 1), k.cx = P2(0, 2), k.cy = P2(1, 2);
  f.camera.emplace(k);
  Eigen::Matrix4d T_C2_R = Eigen::Matrix4d::Identity();
  T_C2_R.block<3, 1>(0, 3) = P2.leftCols<3>().inverse() * P2.col(3);
  f.T_R_V = calib.veloToRectCam();
  f.T_C_V = geometry::SE3::fromMatrix4(T_C2_R * f.T_R_V);
  // One frame, no motion: a constant trajectory around its stamp.
  const geometry::Trajectory still({{-1.0, geometry::SE3()}, {1.0, geometry::SE3()}});
  f.cloud.stamp_s = 0;
  std::fill(f.cloud.time_offset_s.begin(), f.cloud.time_offset_s.end(), 0.0f);
  fusion::CloudFusionConfig fcfg;
  if (lidar) lidar->segment(f.cloud);  // the Velodyne frame is the sensor frame
  fcfg.mode = lidar ? fusion::FusionMode::kFused : fusion::FusionMode::kCameraOnly;
  fcfg.lidar_line_spacing_rad = 26.9 * M_PI / 180 / 64;  // HDL-64E: 26.9 degrees over 64 lines
  fcfg.tolerance_scale = tolerance_scale;
  fcfg.clustering = clustering;
  f.fusion = fusion::fuseCloud(f.cloud, classes, still, geometry::SE3(), {{&*f.camera, f.T_C_V.inverse(), 0.0, &f.scores, f.dets}}, fcfg,
                               &f.in_camera);
  return f;
}

}  // namespace

KittiFrameResult runKittiFrame(const KittiFrameOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  const fs::path root(o.kitti), out(o.out);
  requireKittiFrameFiles(root, o.frame);
  chooseImageScale(o.image_scale, perception::kCityscapesTrainingFocalPx, {});  // a bad value fails before the networks load
  const perception::ImageSegmenter segmenter(perception::loadImageModelConfig(o.segmenter), space);
  const perception::ObjectDetector detector(perception::loadImageModelConfig(o.detector), space);
  std::optional<perception::LidarSegmenter> lidar;
  if (!o.lidar_model.empty()) lidar.emplace(perception::LidarSegmenter::load(o.lidar_model));
  FusedKittiFrame f =
      fuseKittiFrame(root, o.frame, segmenter, detector, lidar ? &*lidar : nullptr, o.tolerance_scale, o.clustering, space.size(), o.image_scale);
  fs::create_directories(out);
  feedback.line("segmentation: " + segmenter.backend().describe() + " (" + timingLine(f.segmentation) + ")");
  feedback.line("detection: " + std::to_string(f.dets.size()) + " boxes (" + timingLine(f.detection) + ")");
  const cv::Mat& image = f.image;
  core::PointCloud& cloud = f.cloud;
  const geometry::PinholeCamera& camera = *f.camera;
  const auto& dets = f.dets;

  // The fused image (segmentation and detections, Eq. 6-7; no depth, no thermal camera).
  fusion::ImageFusion image_fusion({}, space, camera);
  const core::ProbImage fused = image_fusion.fuse(f.scores, cv::Mat(), geometry::SE3(), dets, std::nullopt);
  std::vector<fs::path> written = eval::writeSemanticImage(out / (o.frame + "_fused"), fused, space, image, false);
  cv::Mat labels(fused.height(), fused.width(), CV_8UC1);
  const auto argmax = fused.argmaxLabels();
  std::copy(argmax.begin(), argmax.end(), labels.data);
  cv::Mat picture = eval::overlay(image, eval::colorizeLabels(labels, space));
  eval::drawDetections(picture, dets, space);
  written.push_back(out / (o.frame + "_overlay.png"));
  io::writeImage(written.back(), picture);
  written.push_back(out / (o.frame + "_cloud_fused.ply"));
  io::writePly(written.back(), cloud, &space, {true, true});

  KittiFrameResult r;
  r.image_scale = f.image_scale;
  r.segmentation = f.segmentation, r.detection = f.detection, r.fusion = f.fusion;
  r.scores = scoreBoxes(cloud, f.in_camera, f.T_R_V, camera, f.T_C_V, f.objects, dets, space);
  written.push_back(out / (o.frame + "_cloud_labels.png"));
  io::writeImage(written.back(), drawCloudLabels(image, cloud, cloud.argmaxLabels(), f.in_camera, camera, f.T_C_V, space));
  const std::string describe = segmenter.backend().describe();
  written.push_back(out / "metrics.json");
  io::atomicWriteText(written.back(), kittiMetrics(o, r, dets.size()).dump(2) + "\n");
  written.push_back(out / "report.md");
  r.report_md = kittiReport(o, r, describe, dets.size());
  io::atomicWriteText(written.back(), r.report_md);
  r.written = std::move(written);
  return r;
}

void KittiPseudoLabelOptions::validate() const {
  if (frames.empty()) throw std::invalid_argument("kitti-labelprop: frames: at least one FOLDER/FRAME is needed");
  for (const auto& f : frames) {
    if (fs::path(f).filename().empty() || fs::path(f).parent_path().empty()) {
      throw std::invalid_argument("kitti-labelprop: frames: '" + f + "' is not FOLDER/FRAME (e.g. ../shared/data/kitti_object_more/000001)");
    }
  }
  if (!(min_confidence > 0 && min_confidence <= 1)) throw std::invalid_argument("kitti-labelprop: min_confidence must be in (0, 1]");
  if (out.empty()) throw std::invalid_argument("kitti-labelprop: out: required");
  chooseImageScale(image_scale, perception::kCityscapesTrainingFocalPx, {});  // a bad value fails before the networks load
  ground.validate();
}

namespace {

std::size_t labelledPoints(const KittiPseudoLabelFrame& f) { return f.labels.labelled + f.outside.labelled - f.ground.reset; }

std::string kittiPseudoLabelReport(const KittiPseudoLabelOptions& o, const KittiPseudoLabelResult& r, const core::LabelSpace& space) {
  std::ostringstream md;
  md << std::fixed << std::setprecision(1);
  md << "# Camera-only pseudo-labels of real KITTI scans (label propagation on real data)\n\n"
     << "- segmentation `" << o.segmenter << "`, detection `" << o.detector << "`, camera-only cloud fusion (s = " << o.tolerance_scale
     << ")\n- a point is labelled where its fused probability is >= " << std::setprecision(2) << o.min_confidence << std::setprecision(1)
     << "; ground reset " << (o.ground_reset ? "on" : "off") << "; "
     << (o.lidar_model.empty() ? std::string("points outside the camera stay unlabelled")
                               : "points outside the camera labelled by the LiDAR network `" + o.lidar_model +
                                     "` where its own probability reaches the same threshold (self-training)")
     << "\n\n| scan | frame | points | in the camera | confident | below the threshold | outside the camera, confident | reset on the ground | labelled |\n"
     << "|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    const KittiPseudoLabelFrame& f = r.frames[k];
    md << "| " << k << " | `" << f.frame << "` | " << f.points << " | " << f.in_camera << " | " << f.labels.labelled << " | "
       << f.labels.low_confidence << " | " << f.outside.labelled << " | " << f.ground.reset << " | " << labelledPoints(f) << " |\n";
  }
  md << "\nPseudo-labelled points per class:\n\n| class |";
  for (std::size_t k = 0; k < r.frames.size(); ++k) md << " scan " << k << " |";
  md << "\n|---|";
  for (std::size_t k = 0; k < r.frames.size(); ++k) md << "---|";
  md << "\n";
  for (core::ClassId c = 0; c < space.size(); ++c) {
    std::size_t any = 0;
    for (const auto& f : r.frames) any += f.class_points[c];
    if (any == 0) continue;
    md << "| " << space.info(c).name << " |";
    for (const auto& f : r.frames) md << " " << f.class_points[c] << " |";
    md << "\n";
  }
  md << "\nThe labels drawn over each image: `pictures/SCAN_pseudo_labels.png`.\n";
  return md.str();
}

}  // namespace

KittiPseudoLabelResult pseudoLabelKittiFrames(const KittiPseudoLabelOptions& o, const core::LabelSpace& space, const Feedback& feedback) {
  o.validate();
  // Every frame's files before anything is written: a missing one names itself and leaves no
  // half dataset behind (a file that fails to parse later still can; kitti_labelprop.json,
  // written last, marks a complete one).
  for (const auto& f : o.frames) requireKittiFrameFiles(fs::path(f).parent_path(), fs::path(f).filename().string());
  const fs::path out(o.out);
  const perception::ImageSegmenter segmenter(perception::loadImageModelConfig(o.segmenter), space);
  const perception::ObjectDetector detector(perception::loadImageModelConfig(o.detector), space);
  std::optional<perception::LidarSegmenter> lidar;
  if (!o.lidar_model.empty()) {
    lidar.emplace(perception::LidarSegmenter::load(o.lidar_model));
    if (lidar->config().class_names.size() != space.size()) {
      throw std::invalid_argument("kitti-labelprop: lidar_model '" + o.lidar_model + "' has " +
                                  std::to_string(lidar->config().class_names.size()) +
                                  " classes; the label space has " + std::to_string(space.size()));
    }
  }
  fs::create_directories(out / "pictures");
  io::KittiSequenceWriter writer(out, o.sequence_id, space);
  KittiPseudoLabelResult r;
  nlohmann::ordered_json frames = nlohmann::ordered_json::array();
  for (std::size_t k = 0; k < o.frames.size(); ++k) {
    const fs::path spec(o.frames[k]);
    FusedKittiFrame f = fuseKittiFrame(spec.parent_path(), spec.filename().string(), segmenter, detector, nullptr, o.tolerance_scale,
                                       fusion::BoxClustering::kEuclidean, space.size(), o.image_scale);
    KittiPseudoLabelFrame pf;
    pf.frame = o.frames[k];
    pf.points = f.cloud.size();
    pf.in_camera = f.fusion.in_any_camera;
    // The single-scan pseudo-labels of Sec. 3.5: argmax where confident, the camera's points only.
    std::vector<core::ClassId> labels = labelprop::pseudoLabelsFromCloud(f.cloud, o.min_confidence, &f.in_camera, &pf.labels);
    if (lidar) {
      // Self-training: the network's own distribution where no camera sees the point. Its
      // labels never overwrite the camera's: on real scans the camera is the better teacher.
      core::PointCloud own = f.cloud;
      lidar->segment(own);
      std::vector<bool> outside(f.in_camera.size());
      for (std::size_t i = 0; i < outside.size(); ++i) outside[i] = !f.in_camera[i];
      const std::vector<core::ClassId> more = labelprop::pseudoLabelsFromCloud(own, o.min_confidence, &outside, &pf.outside);
      for (std::size_t i = 0; i < labels.size(); ++i) {
        if (outside[i]) labels[i] = more[i];
      }
    }
    // The Velodyne frame's z is up (the sensor rides level on the car), as the reset needs.
    if (o.ground_reset) pf.ground = labelprop::groundReset(f.cloud, labels, space, o.ground);
    pf.class_points.assign(space.size(), 0);
    for (const core::ClassId c : labels) {
      if (c < space.size()) ++pf.class_points[c];
    }
    // Each frame is a scan of its own: no motion between them, stamps one second apart.
    writer.writeScan(k, f.cloud, labels, geometry::SE3(), static_cast<double>(k));
    io::writeImage(out / "pictures" / (std::to_string(k) + "_pseudo_labels.png"),
                   drawCloudLabels(f.image, f.cloud, labels, f.in_camera, *f.camera, f.T_C_V, space));
    std::ostringstream line;
    line << o.frames[k] << ": " << pf.labels.labelled << " of " << pf.in_camera << " camera points labelled, ";
    if (lidar) line << pf.outside.labelled << " of " << pf.points - pf.in_camera << " outside the camera by the LiDAR network, ";
    line << pf.ground.reset
         << " reset on the ground (" << timingLine(f.segmentation) << ")";
    feedback.line(line.str());
    feedback.step(k + 1, o.frames.size(), "pseudo-labelling");
    nlohmann::ordered_json classes = nlohmann::ordered_json::object();
    for (core::ClassId c = 0; c < space.size(); ++c) {
      if (pf.class_points[c]) classes[space.info(c).name] = pf.class_points[c];
    }
    frames.push_back({{"frame", pf.frame}, {"points", pf.points}, {"in_camera", pf.in_camera}, {"confident", pf.labels.labelled},
                      {"low_confidence", pf.labels.low_confidence}, {"outside_confident", pf.outside.labelled},
                      {"ground_reset", pf.ground.reset}, {"labelled", labelledPoints(pf)}, {"classes", classes}});
    r.frames.push_back(std::move(pf));
  }
  writer.finish();
  r.report_md = kittiPseudoLabelReport(o, r, space);
  io::atomicWriteText(out / "kitti_labelprop.md", r.report_md);
  const nlohmann::ordered_json j = {{"segmenter", o.segmenter}, {"image_scale", o.image_scale}, {"detector", o.detector}, {"min_confidence", o.min_confidence},
                                    {"lidar_model", o.lidar_model}, {"ground_reset", o.ground_reset}, {"frames", frames}};
  io::atomicWriteText(out / "kitti_labelprop.json", j.dump(2) + "\n");
  return r;
}

std::vector<ThermalDetections> detectInThermalImages(const std::vector<std::string>& images, const std::string& detector_yaml,
                                                     const fs::path& out, const core::LabelSpace& space, const Feedback& feedback) {
  const perception::ObjectDetector detector(perception::loadImageModelConfig(detector_yaml), space);
  fs::create_directories(out);
  feedback.line("thermal detection with `" + detector_yaml + "`: an RGB-trained person detector standing in for a "
                "thermal-trained one (no thermal weights are available), on AGC-normalised grey images");
  std::vector<ThermalDetections> results;
  for (const auto& path : images) {
    // A palette-rendered JPEG as grey, widened to 16 bit for the AGC of the raw stream.
    const cv::Mat grey = readImageOrThrow(path, cv::IMREAD_GRAYSCALE);
    cv::Mat raw16;
    grey.convertTo(raw16, CV_16U, 257.0);
    const cv::Mat agc = perception::thermalAgc(raw16);
    perception::ImageTiming t;
    const auto dets = detector.detect(agc, &t);
    cv::Mat picture;
    cv::cvtColor(agc, picture, cv::COLOR_GRAY2BGR);
    eval::drawDetections(picture, dets, space);
    const fs::path file = out / (fs::path(path).stem().string() + "_detections.png");
    io::writeImage(file, picture);
    std::ostringstream line;
    line << path << ": " << grey.cols << "x" << grey.rows << ", " << dets.size() << " person detections";
    for (const auto& d : dets) line << " (" << std::lround(100 * d.score) << " %)";
    line << "; " << timingLine(t) << " -> " << file.string();
    feedback.line(line.str());
    results.push_back({path, dets, t, file});
  }
  return results;
}

}  // namespace semfuse::workflows
