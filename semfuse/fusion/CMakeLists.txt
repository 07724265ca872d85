semfuse_add_module(fusion
  SOURCES fusion_config.cpp cloud_fusion.cpp image_fusion.cpp
  PUBLIC_DEPS semfuse::geometry semfuse::core opencv_core
  PRIVATE_DEPS TBB::tbb tsl::robin_map)
