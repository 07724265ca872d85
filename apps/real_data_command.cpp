// Real networks on real data (docs/perception.md):
//   semfuse kitti-frame     ENet and FastestDet on a KITTI object frame, fused into its
//                           Velodyne scan with the KITTI calibration (camera-only mode), with
//                           the share of the points in the ground-truth car boxes labelled car
//   semfuse thermal-detect  AGC and the person detector on thermal images
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "commands.hpp"
#include "info_command.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/eval/pictures.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/perception/image_models.hpp"
#include "semfuse/perception/thermal_agc.hpp"

namespace semfuse::apps {
namespace {

namespace fs = std::filesystem;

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

struct KittiFrameOptions {
  std::string kitti, frame = "000008", segmenter = "config/models/enet_cityscapes.yaml", detector = "config/models/fastestdet.yaml", out;
  /// s of Eq. (5). The paper's 1.5 is for the OS0-128's 0.7 degree line spacing; KITTI's
  /// HDL-64E has 0.42 degrees, and a car's points break up at its windows and along the
  /// sparser lower lines by more than 1.5 spacings (docs/perception.md: the sweep).
  double tolerance_scale = 6.0;
  std::string clustering = "euclidean";
};

void runKittiFrame(const KittiFrameOptions& o, const core::LabelSpace& space) {
  const fs::path root(o.kitti), out(o.out);
  const cv::Mat image = readImageOrThrow(root / "image_2" / (o.frame + ".png"), cv::IMREAD_COLOR);
  core::PointCloud cloud = io::readKittiBin(root / "velodyne" / (o.frame + ".bin"));
  const io::KittiCalib calib = io::KittiCalib::read(root / "calib" / (o.frame + ".txt"));
  const fs::path label_file = root / "label_2" / (o.frame + ".txt");
  const std::vector<io::KittiObject> objects = fs::exists(label_file) ? io::readKittiObjects(label_file) : std::vector<io::KittiObject>{};
  fs::create_directories(out);

  const perception::ImageSegmenter segmenter(perception::loadImageModelConfig(o.segmenter), space);
  const perception::ObjectDetector detector(perception::loadImageModelConfig(o.detector), space);
  perception::ImageTiming seg_t, det_t;
  const core::ProbImage scores = segmenter.segment(image, &seg_t);
  const std::vector<core::Detection2D> dets = detector.detect(image, &det_t);
  std::cout << "segmentation: " << segmenter.backend().describe() << " (" << timingLine(seg_t) << ")\n"
            << "detection: " << dets.size() << " boxes (" << timingLine(det_t) << ")\n";

  // The left colour camera: P2 = K [I | t] in the rectified frame of camera 0, so
  // T_C2_V = [I | t] * R0_rect * Tr_velo_to_cam. The base frame is the Velodyne's.
  const Eigen::Matrix<double, 3, 4> P2 = calib.matrix3x4("P2");
  geometry::PinholeIntrinsics k;
  k.width = image.cols;
  k.height = image.rows;
  k.fx = P2(0, 0), k.fy = P2(1, 1), k.cx = P2(0, 2), k.cy = P2(1, 2);
  const geometry::PinholeCamera camera(k);
  Eigen::Matrix4d T_C2_R = Eigen::Matrix4d::Identity();
  T_C2_R.block<3, 1>(0, 3) = P2.leftCols<3>().inverse() * P2.col(3);
  const Eigen::Matrix4d T_R_V = calib.veloToRectCam();
  const geometry::SE3 T_C_V = geometry::SE3::fromMatrix4(T_C2_R * T_R_V);
  // One frame, no motion: a constant trajectory around its stamp.
  const geometry::Trajectory still({{-1.0, geometry::SE3()}, {1.0, geometry::SE3()}});
  cloud.stamp_s = 0;
  std::fill(cloud.time_offset_s.begin(), cloud.time_offset_s.end(), 0.0f);
  fusion::CloudFusionConfig fcfg;
  fcfg.mode = fusion::FusionMode::kCameraOnly;  // no LiDAR network for the HDL-64E here
  fcfg.lidar_line_spacing_rad = 26.9 * M_PI / 180 / 64;  // HDL-64E: 26.9 degrees over 64 lines
  fcfg.tolerance_scale = o.tolerance_scale;
  fcfg.clustering = fusion::parseBoxClustering(o.clustering);
  std::vector<bool> in_camera;
  const fusion::CloudFusionStats fst =
      fusion::fuseCloud(cloud, space.size(), still, geometry::SE3(), {{&camera, T_C_V.inverse(), 0.0, &scores, dets}}, fcfg, &in_camera);

  // The fused image (segmentation and detections, Eq. 6-7; no depth, no thermal camera).
  fusion::ImageFusion image_fusion({}, space, camera);
  const core::ProbImage fused = image_fusion.fuse(scores, cv::Mat(), geometry::SE3(), dets, std::nullopt);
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

  // The points inside the ground-truth car boxes (Velodyne to the rectified camera frame).
  const std::vector<core::ClassId> pred = cloud.argmaxLabels();
  const core::ClassId car = space.id("car");
  std::size_t in_box = 0, in_box_car = 0, outside = 0, outside_car = 0, cars = 0;
  nlohmann::ordered_json boxes = nlohmann::ordered_json::array();
  std::vector<std::size_t> per_box(objects.size(), 0), per_box_car(objects.size(), 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!in_camera[i]) continue;
    const Eigen::Vector3d p_R = (T_R_V * cloud.positions[i].cast<double>().homogeneous()).head<3>();
    bool inside_any = false, inside_car = false;
    for (std::size_t b = 0; b < objects.size(); ++b) {
      if (objects[b].type == "DontCare" || !objects[b].contains(p_R)) continue;
      inside_any = true;
      ++per_box[b];
      per_box_car[b] += pred[i] == car;
      inside_car = inside_car || objects[b].type == "Car";
    }
    if (inside_car) {
      ++in_box;
      in_box_car += pred[i] == car;
    } else if (!inside_any) {
      ++outside;
      outside_car += pred[i] == car;
    }
  }
  for (std::size_t b = 0; b < objects.size(); ++b) {
    if (objects[b].type != "Car") continue;
    ++cars;
    boxes.push_back({{"box", b}, {"points", per_box[b]}, {"labelled_car", per_box_car[b]}});
  }
  const double share_in = in_box ? static_cast<double>(in_box_car) / in_box : 0.0;
  const double share_out = outside ? static_cast<double>(outside_car) / outside : 0.0;
  std::ostringstream md;
  md << std::fixed << std::setprecision(1);
  md << "# KITTI frame " << o.frame << ": real networks fused into the scan\n\n"
     << "- segmentation: `" << o.segmenter << "`, " << segmenter.backend().describe() << "; " << timingLine(seg_t) << "\n"
     << "- detection: `" << o.detector << "`, " << dets.size() << " boxes; " << timingLine(det_t) << "\n"
     << "- cloud fusion, camera-only (no LiDAR network for the HDL-64E), box clustering " << o.clustering << " with s = "
     << o.tolerance_scale << ": " << fst.in_any_camera << " of " << fst.points
     << " points in the camera, " << fst.detection_updates << " updated by a detection\n"
     << "- points in the " << cars << " ground-truth car boxes labelled car: **" << 100 * share_in << " %** (" << in_box_car << " of "
     << in_box << "; the issue's target: at least 80 %)\n"
     << "- points in the camera outside every box labelled car: " << 100 * share_out << " % (" << outside_car << " of " << outside << ")\n\n"
     << "| car box | points | labelled car |\n|---|---|---|\n";
  for (const auto& b : boxes) {
    const auto n = b["points"].get<std::size_t>(), c = b["labelled_car"].get<std::size_t>();
    md << "| " << b["box"].get<std::size_t>() << " | " << n << " | " << (n ? 100.0 * c / n : 0.0) << " % |\n";
  }
  md << "\n![overlay](" << o.frame << "_overlay.png)\n";
  nlohmann::ordered_json j = {{"frame", o.frame},
                              {"segmenter", o.segmenter},
                              {"detector", o.detector},
                              {"detections", dets.size()},
                              {"points", fst.points},
                              {"points_in_camera", fst.in_any_camera},
                              {"car_box_points", in_box},
                              {"car_box_points_labelled_car", share_in},
                              {"outside_points", outside},
                              {"outside_points_labelled_car", share_out},
                              {"boxes", boxes},
                              {"timing_ms", {{"segmentation", {seg_t.preprocess_ms, seg_t.network_ms, seg_t.postprocess_ms}},
                                             {"detection", {det_t.preprocess_ms, det_t.network_ms, det_t.postprocess_ms}}}}};
  written.push_back(out / "metrics.json");
  io::atomicWriteText(written.back(), j.dump(2) + "\n");
  written.push_back(out / "report.md");
  io::atomicWriteText(written.back(), md.str());
  std::cout << md.str() << "\n";
  for (const auto& p : written) std::cout << p.string() << "\n";
}

void runThermalDetect(const std::vector<std::string>& images, const std::string& detector_yaml, const fs::path& out,
                      const core::LabelSpace& space) {
  const perception::ObjectDetector detector(perception::loadImageModelConfig(detector_yaml), space);
  fs::create_directories(out);
  std::cout << "thermal detection with `" << detector_yaml << "`: an RGB-trained person detector standing in for a "
               "thermal-trained one (no thermal weights are available), on AGC-normalised grey images\n";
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
    std::cout << path << ": " << grey.cols << "x" << grey.rows << ", " << dets.size() << " person detections";
    for (const auto& d : dets) std::cout << " (" << std::lround(100 * d.score) << " %)";
    std::cout << "; " << timingLine(t) << " -> " << file.string() << "\n";
  }
}

}  // namespace

void addRealDataCommands(CLI::App& app, const GlobalOptions& global) {
  {
    auto* cmd = app.add_subcommand("kitti-frame", "ENet and FastestDet on a KITTI object frame, fused into its scan (camera-only), with the car boxes' share labelled car");
    auto o = std::make_shared<KittiFrameOptions>();
    cmd->add_option("--kitti", o->kitti, "KITTI object folder (image_2, velodyne, calib, label_2)")->required();
    cmd->add_option("--frame", o->frame, "frame name")->capture_default_str();
    cmd->add_option("--segmenter", o->segmenter, "segmentation model YAML")->capture_default_str();
    cmd->add_option("--detector", o->detector, "detection model YAML")->capture_default_str();
    cmd->add_option("--out", o->out, "output folder")->required();
    cmd->add_option("--tolerance-scale", o->tolerance_scale, "s of Eq. (5), the box clustering's tolerance")->capture_default_str();
    cmd->add_option("--clustering", o->clustering, "box clustering: euclidean (the paper), depth-band or none")->capture_default_str();
    cmd->callback([o, &global] { runKittiFrame(*o, loadLabelSpace(global)); });
  }
  {
    auto* cmd = app.add_subcommand("thermal-detect", "AGC and the person detector on thermal images; the detections drawn");
    auto images = std::make_shared<std::vector<std::string>>();
    auto detector = std::make_shared<std::string>("config/models/yolo_fastest_body.yaml");
    auto out = std::make_shared<std::string>();
    cmd->add_option("--images", *images, "thermal images (8-bit palette JPEG or PNG, read as grey)")->required();
    cmd->add_option("--detector", *detector, "detection model YAML")->capture_default_str();
    cmd->add_option("--out", *out, "output folder")->required();
    cmd->callback([=, &global] { runThermalDetect(*images, *detector, *out, loadLabelSpace(global)); });
  }
}

}  // namespace semfuse::apps
