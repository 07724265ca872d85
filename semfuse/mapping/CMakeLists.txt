semfuse_add_module(mapping
  SOURCES semantic_map.cpp map_export.cpp
  PUBLIC_DEPS semfuse::io semfuse::geometry semfuse::core tsl::robin_map
  PRIVATE_DEPS ZLIB::ZLIB)
