semfuse_add_module(perception
  SOURCES thermal_agc.cpp
  PUBLIC_DEPS semfuse::core opencv_core)
