semfuse_add_module(perception
  SOURCES thermal_agc.cpp range_image_input.cpp lidar_segmenter.cpp image_models.cpp espnetv2.cpp nhwc_kernels.cpp
          sequence_perception.cpp
  PUBLIC_DEPS semfuse::io semfuse::geometry semfuse::core opencv_core
  PRIVATE_DEPS opencv_dnn opencv_imgproc ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json yaml-cpp)
# The kernels never rely on floating-point exceptions; with GCC's default -ftrapping-math the
# clamps (max, min) and float-to-int conversions of the soft-max's e^x keep its loop scalar.
set_source_files_properties(nhwc_kernels.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
