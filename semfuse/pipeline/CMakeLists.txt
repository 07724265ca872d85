semfuse_add_module(pipeline
  SOURCES scan_fusion.cpp frame_sync.cpp
  PUBLIC_DEPS semfuse::fusion semfuse::perception semfuse::sim semfuse::io semfuse::core)
