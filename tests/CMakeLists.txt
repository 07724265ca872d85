include(GoogleTest)

add_library(semfuse_test_utils STATIC test_utils/test_utils.cpp)
target_include_directories(semfuse_test_utils PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(semfuse_test_utils PUBLIC semfuse::core GTest::gtest)
target_compile_definitions(semfuse_test_utils PRIVATE SEMFUSE_SHARED_DIR="${SEMFUSE_SHARED_DIR}")
semfuse_target_options(semfuse_test_utils)

# semfuse_add_test(NAME SOURCES ... LIBS ...): one GoogleTest program a module, its tests
# labelled with the module (test_core -> core), so `ctest -L core` runs them.
function(semfuse_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE semfuse_test_utils GTest::gtest_main ${ARG_LIBS})
  semfuse_target_options(${name})
  string(REPLACE "test_" "" module ${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module})
endfunction()

semfuse_add_test(test_core
  SOURCES core/test_label_space.cpp core/test_log_prob.cpp core/test_containers.cpp
  LIBS semfuse::core)
semfuse_add_test(test_geometry
  SOURCES geometry/test_se3_trajectory.cpp geometry/test_pinhole_camera.cpp
          geometry/test_spherical_projection.cpp
  LIBS semfuse::geometry opencv_calib3d)
semfuse_add_test(test_io
  SOURCES io/test_kitti.cpp io/test_ply_pcd.cpp io/test_image_ouster.cpp io/test_real_data.cpp
  LIBS semfuse::io opencv_imgcodecs)

# The command line on good and bad input: exit status and what it prints.
add_test(NAME cli.version COMMAND semfuse --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "semfuse [0-9]+\\.[0-9]+")
add_test(NAME cli.info_label_space COMMAND semfuse info ${SEMFUSE_CONFIG_DIR}/labels/semfuse15.yaml)
set_tests_properties(cli.info_label_space PROPERTIES PASS_REGULAR_EXPRESSION "15 classes")
add_test(NAME cli.info_missing_file COMMAND semfuse info /nonexistent/scan.bin)
set_tests_properties(cli.info_missing_file PROPERTIES WILL_FAIL TRUE)
