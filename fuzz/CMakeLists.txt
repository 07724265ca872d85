# libFuzzer targets (clang; configure with -DSEMFUSE_FUZZ=ON, scripts/fuzz.sh does it):
# the MCAP, ROS 1 bag and Ouster readers on arbitrary bytes, under ASan and UBSan.
foreach(target fuzz_mcap fuzz_ros1_bag fuzz_ouster)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE semfuse::io)
  semfuse_target_options(${target})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
