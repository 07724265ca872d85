semfuse_add_module(pipeline
  SOURCES scan_fusion.cpp frame_sync.cpp runtime.cpp pipeline_config.cpp label_propagation.cpp
  PUBLIC_DEPS semfuse::labelprop semfuse::eval semfuse::fusion semfuse::mapping semfuse::perception semfuse::sim semfuse::io semfuse::core
  PRIVATE_DEPS TBB::tbb nlohmann_json::nlohmann_json yaml-cpp)
