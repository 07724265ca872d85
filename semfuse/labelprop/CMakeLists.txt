semfuse_add_module(labelprop
  SOURCES pseudo_labels.cpp
  PUBLIC_DEPS semfuse::mapping semfuse::core)
