# libFuzzer targets (clang; configure with -DSEMFUSE_FUZZ=ON, scripts/fuzz.sh does it): every
# reader of outside files on arbitrary bytes, under ASan and UBSan. The pipeline's and
# training's YAML configs go through the same io/yaml_reader.hpp as the topic mapping
# (fuzz_configs); targets of their own would build the LibTorch modules under the fuzzer.
foreach(target fuzz_mcap fuzz_ros1_bag fuzz_ouster fuzz_kitti fuzz_clouds fuzz_configs)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE semfuse::io semfuse::mapping)
  semfuse_target_options(${target})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
