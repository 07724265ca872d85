#pragma once
/// Camera perception, one stage per camera (paper Sec. 3.2): the frame's segmentation and
/// detections (the image networks or the simulator's error models), kept in the camera's
/// frame buffer for synchronisation and handed to the camera's image fusion.

#include "semfuse/pipeline/stage_context.hpp"

namespace semfuse::pipeline {

class CameraStage : public Stage<Job> {
 public:
  /// `image_out`: the camera's image fusion input (nullptr: none).
  CameraStage(StageContext& ctx, std::size_t camera, BoundedQueue<ImageJob>* image_out);
  void start();

 private:
  void process(const Job& job);
  std::size_t camera_;
  BoundedQueue<ImageJob>* image_out_;
};

}  // namespace semfuse::pipeline
