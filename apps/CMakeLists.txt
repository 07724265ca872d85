add_executable(semfuse main.cpp info_command.cpp simulate_command.cpp preview_command.cpp fuse_command.cpp eval_command.cpp lidar_stats_command.cpp range_image_command.cpp lidar_net_command.cpp run_command.cpp labelprop_command.cpp experiment_command.cpp real_data_command.cpp progress.cpp)
target_link_libraries(semfuse PRIVATE semfuse::workflows semfuse::pipeline semfuse::learning semfuse::eval semfuse::perception semfuse::sim semfuse::io
                      CLI11::CLI11 yaml-cpp nlohmann_json::nlohmann_json TBB::tbb opencv_core opencv_imgproc opencv_imgcodecs)
target_compile_definitions(semfuse PRIVATE SEMFUSE_VERSION="${PROJECT_VERSION}")
semfuse_target_options(semfuse)
install(TARGETS semfuse EXPORT semfuseTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
