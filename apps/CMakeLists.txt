add_executable(semfuse main.cpp info_command.cpp)
target_link_libraries(semfuse PRIVATE semfuse::io CLI11::CLI11 yaml-cpp nlohmann_json::nlohmann_json
                      opencv_core)
target_compile_definitions(semfuse PRIVATE SEMFUSE_VERSION="${PROJECT_VERSION}")
semfuse_target_options(semfuse)
install(TARGETS semfuse EXPORT semfuseTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
