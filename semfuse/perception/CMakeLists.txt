semfuse_add_module(perception
  SOURCES thermal_agc.cpp range_image_input.cpp
  PUBLIC_DEPS semfuse::geometry semfuse::core opencv_core)
