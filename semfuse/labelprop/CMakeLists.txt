semfuse_add_module(labelprop
  SOURCES pseudo_labels.cpp virtual_scan.cpp
  PUBLIC_DEPS semfuse::mapping semfuse::io semfuse::geometry semfuse::core)
