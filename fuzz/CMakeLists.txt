# libFuzzer targets (clang; configure with -DSEMFUSE_FUZZ=ON, scripts/fuzz.sh does it): every
# reader of outside files on arbitrary bytes, under ASan and UBSan.
foreach(target fuzz_mcap fuzz_ros1_bag fuzz_ouster fuzz_kitti fuzz_clouds fuzz_configs)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE semfuse::io semfuse::mapping)
  semfuse_target_options(${target})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
# The pipeline config's and the world file's readers are compiled in with what they need, not
# linked from their modules: those link the LibTorch ones (perception), which would more than
# double the fuzz build, and the fusion kernels use GCC's vector extensions. The training config's validation lives in the LibTorch code itself
# (learning/trainer.cpp), so its reader is fuzzed only through io/yaml_reader.hpp.
target_sources(fuzz_configs PRIVATE ${PROJECT_SOURCE_DIR}/semfuse/pipeline/pipeline_config.cpp
               ${PROJECT_SOURCE_DIR}/semfuse/fusion/fusion_config.cpp
               ${PROJECT_SOURCE_DIR}/semfuse/sim/world_gen.cpp ${PROJECT_SOURCE_DIR}/semfuse/sim/world.cpp
               ${PROJECT_SOURCE_DIR}/semfuse/sim/mesh.cpp)
target_link_libraries(fuzz_configs PRIVATE semfuse::geometry yaml-cpp)
