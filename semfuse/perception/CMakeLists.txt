semfuse_add_module(perception
  SOURCES thermal_agc.cpp range_image_input.cpp lidar_segmenter.cpp image_models.cpp espnetv2.cpp nhwc_kernels.cpp
          sequence_perception.cpp
  PUBLIC_DEPS semfuse::io semfuse::geometry semfuse::core opencv_core
  PRIVATE_DEPS opencv_dnn opencv_imgproc ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json yaml-cpp)
