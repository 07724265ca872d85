add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE semfuse::geometry benchmark::benchmark)
semfuse_target_options(bench_core)

add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE semfuse::sim benchmark::benchmark TBB::tbb)
semfuse_target_options(bench_sim)

add_executable(bench_fusion bench_fusion.cpp)
target_link_libraries(bench_fusion PRIVATE semfuse::fusion semfuse::sim benchmark::benchmark TBB::tbb)
semfuse_target_options(bench_fusion)

find_package(octomap REQUIRED)
add_executable(bench_mapping bench_mapping.cpp)
target_link_libraries(bench_mapping PRIVATE semfuse::mapping semfuse::sim benchmark::benchmark ${OCTOMAP_LIBRARIES})
target_include_directories(bench_mapping SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
semfuse_target_options(bench_mapping)

add_executable(bench_lidar bench_lidar.cpp)
# LibTorch too: BM_ForwardLayout runs the module itself (perception/salsanext.hpp).
target_link_libraries(bench_lidar PRIVATE semfuse::perception benchmark::benchmark ${TORCH_LIBRARIES})
semfuse_target_options(bench_lidar)

add_executable(bench_perception bench_perception.cpp)
target_link_libraries(bench_perception PRIVATE semfuse::perception benchmark::benchmark opencv_imgcodecs opencv_imgproc)
target_compile_definitions(bench_perception PRIVATE SEMFUSE_SHARED_DIR="${SEMFUSE_SHARED_DIR}" SEMFUSE_CONFIG_DIR="${SEMFUSE_CONFIG_DIR}")
semfuse_target_options(bench_perception)

add_executable(bench_bag bench_bag.cpp)
target_link_libraries(bench_bag PRIVATE semfuse::io semfuse::core benchmark::benchmark opencv_core)
semfuse_target_options(bench_bag)
