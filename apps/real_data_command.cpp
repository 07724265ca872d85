// Real networks on real data (docs/perception.md):
//   semfuse kitti-frame     the image networks on a KITTI object frame, fused into its
//                           Velodyne scan with the KITTI calibration (camera-only, or fused
//                           with a LiDAR network), scored per ground-truth box and class
//   semfuse thermal-detect  AGC and the person detector on thermal images
//   semfuse kitti-labelprop camera-only pseudo-labels of KITTI frames' scans, a
//                           SemanticKITTI-layout dataset for `semfuse train`
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/real_data.hpp"

namespace semfuse::apps {
namespace {

struct KittiFrameCli {
  workflows::KittiFrameOptions run;
  std::string clustering = "euclidean";
};

}  // namespace

void addRealDataCommands(CLI::App& app, const GlobalOptions& global) {
  {
    auto* cmd = app.add_subcommand("kitti-frame", "The image networks (and a LiDAR network) on a KITTI object frame, fused into its scan, scored per ground-truth box and class");
    auto cli = std::make_shared<KittiFrameCli>();
    workflows::KittiFrameOptions* o = &cli->run;
    cmd->add_option("--kitti", o->kitti, "KITTI object folder (image_2, velodyne, calib, label_2)")->required();
    cmd->add_option("--frame", o->frame, "frame name")->capture_default_str();
    cmd->add_option("--segmenter", o->segmenter, "segmentation model YAML")->capture_default_str();
    cmd->add_option("--image-scale", o->image_scale,
                    "the segmenter's input scale: auto (objects as large as in its training images: 1131 px / the camera's focal length), config (the model YAML's) or a number")
        ->capture_default_str();
    cmd->add_option("--detector", o->detector, "detection model YAML")->capture_default_str();
    cmd->add_option("--out", o->out, "output folder")->required();
    cmd->add_option("--tolerance-scale", o->tolerance_scale, "s of Eq. (5), the box clustering's tolerance")->capture_default_str();
    cmd->add_option("--clustering", cli->clustering, "box clustering: euclidean (the paper), depth-band or none")->capture_default_str();
    cmd->add_option("--lidar-model", o->lidar_model, "LiDAR network (checkpoint or TorchScript) for the scan: fused mode instead of camera-only");
    cmd->callback([cli, &global] {
      cli->run.clustering = fusion::parseBoxClustering(cli->clustering);
      ConsoleFeedback feedback;
      const workflows::KittiFrameResult r = workflows::runKittiFrame(cli->run, loadLabelSpace(global), feedback);
      std::cout << r.report_md << "\n";
      for (const auto& p : r.written) std::cout << p.string() << "\n";
    });
  }
  {
    auto* cmd = app.add_subcommand("kitti-labelprop", "Label propagation on real data: camera-only pseudo-labels of KITTI frames' scans (paper Sec. 3.5), as a SemanticKITTI-layout dataset");
    auto o = std::make_shared<workflows::KittiPseudoLabelOptions>();
    auto no_reset = std::make_shared<bool>(false);
    cmd->add_option("--frames", o->frames, "KITTI object frames, FOLDER/FRAME each (e.g. ../shared/data/kitti_object_more/000001)")->required();
    cmd->add_option("--out", o->out, "output dataset folder")->required();
    cmd->add_option("--segmenter", o->segmenter, "segmentation model YAML")->capture_default_str();
    cmd->add_option("--image-scale", o->image_scale, "the segmenter's input scale: auto, config or a number (as kitti-frame)")->capture_default_str();
    cmd->add_option("--detector", o->detector, "detection model YAML")->capture_default_str();
    cmd->add_option("--min-confidence", o->min_confidence, "label a point where its fused probability reaches this (the paper: 0.8)")->capture_default_str();
    cmd->add_option("--lidar-model", o->lidar_model,
                    "self-training: a LiDAR network (checkpoint or TorchScript) labels the points outside the camera where its probability "
                    "reaches --min-confidence");
    cmd->add_flag("--no-ground-reset", *no_reset, "keep object labels on the ground plane");
    cmd->add_option("--tolerance-scale", o->tolerance_scale, "s of Eq. (5), the box clustering's tolerance")->capture_default_str();
    cmd->callback([o, no_reset, &global] {
      o->ground_reset = !*no_reset;
      ConsoleFeedback feedback;
      const workflows::KittiPseudoLabelResult r = workflows::pseudoLabelKittiFrames(*o, loadLabelSpace(global), feedback);
      std::cout << r.report_md << "\n";
    });
  }
  {
    auto* cmd = app.add_subcommand("thermal-detect", "AGC and the person detector on thermal images; the detections drawn");
    auto images = std::make_shared<std::vector<std::string>>();
    auto detector = std::make_shared<std::string>("config/models/yolo_fastest_body.yaml");
    auto out = std::make_shared<std::string>();
    cmd->add_option("--images", *images, "thermal images (8-bit palette JPEG or PNG, read as grey)")->required();
    cmd->add_option("--detector", *detector, "detection model YAML")->capture_default_str();
    cmd->add_option("--out", *out, "output folder")->required();
    cmd->callback([=, &global] {
      ConsoleFeedback feedback;
      workflows::detectInThermalImages(*images, *detector, *out, loadLabelSpace(global), feedback);
    });
  }
}

}  // namespace semfuse::apps
