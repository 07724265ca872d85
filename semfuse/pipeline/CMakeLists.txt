semfuse_add_module(pipeline
  SOURCES pipeline_config.cpp sensor_source.cpp scan_fusion.cpp frame_sync.cpp stage_runner.cpp stage_context.cpp camera_stage.cpp lidar_stage.cpp
          cloud_fusion_stage.cpp image_fusion_stage.cpp mapping_stage.cpp sink_stage.cpp source_stage.cpp pipeline_report.cpp
          runtime.cpp
  PUBLIC_DEPS semfuse::fusion semfuse::mapping semfuse::perception semfuse::io semfuse::core
  PRIVATE_DEPS TBB::tbb nlohmann_json::nlohmann_json yaml-cpp)
