semfuse_add_module(fusion
  SOURCES cloud_fusion.cpp
  PUBLIC_DEPS semfuse::geometry semfuse::core)
