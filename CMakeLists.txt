cmake_minimum_required(VERSION 3.25)
project(semfuse VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Real-time multi-modal semantic perception and label propagation")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SEMFUSE_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SEMFUSE_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(SEMFUSE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SEMFUSE_TSAN "Build with ThreadSanitizer (not with SEMFUSE_SANITIZE)" OFF)
option(SEMFUSE_WERROR "Treat warnings as errors on semfuse targets" ON)
option(SEMFUSE_FUZZ "Build the libFuzzer targets (clang; implies the sanitizers)" OFF)
option(SEMFUSE_PYTHON "Build the Python module (import semfuse; pybind11)" ON)
if(SEMFUSE_FUZZ)
  set(SEMFUSE_SANITIZE ON)
endif()
if(SEMFUSE_TSAN AND SEMFUSE_SANITIZE)
  message(FATAL_ERROR "SEMFUSE_TSAN and SEMFUSE_SANITIZE exclude each other: ThreadSanitizer runs alone")
endif()
# The portable default targets the compiler's baseline (x86-64: SSE2, no FMA). On the robot's
# own computer, -DSEMFUSE_ARCH=native (or x86-64-v3, armv8.2-a, ...) lets the vectorised
# log-space kernels use AVX2/FMA or NEON; docs/performance.md has both figures.
set(SEMFUSE_ARCH "" CACHE STRING "Target CPU for -march= (empty: the compiler's portable default)")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(GNUInstallDirs)
include(cmake/SemfuseModule.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs dnn)
find_package(CLI11 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)  # bz2 chunks of ROS 1 bags
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(tsl-robin-map REQUIRED)
# LibTorch (Debian libtorch-dev, CPU): the LiDAR network. Its headers compile slowly, so only
# perception/lidar_segmenter.cpp, perception/espnetv2.cpp, learning/trainer.cpp and
# bench/bench_lidar.cpp include them.
find_package(Torch REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PCAP REQUIRED IMPORTED_TARGET libpcap)
# MCAP chunk compression (io/mcap.cpp).
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)  # fast CRC-32 of MCAP chunks

# Absolute paths baked into the binaries so that tests and the CLI find the built-in
# configuration in the source tree and the shared real data beside the checkout.
set(SEMFUSE_CONFIG_DIR "${CMAKE_CURRENT_SOURCE_DIR}/config")
set(SEMFUSE_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH
    "Folder with real data and models (skipped cleanly when absent)")

add_subdirectory(semfuse)
add_subdirectory(apps)
if(SEMFUSE_PYTHON AND NOT SEMFUSE_SANITIZE AND NOT SEMFUSE_TSAN)
  # Python loads the module into its own process: the sanitizers' runtimes would have to be
  # preloaded, so the sanitizer builds leave it out.
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Debian's Python, whose python3-* packages the module's tests use")
  add_subdirectory(python)
endif()

if(SEMFUSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(SEMFUSE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(SEMFUSE_FUZZ)
  add_subdirectory(fuzz)
endif()

# Installation and an exported CMake package: find_package(semfuse) then link semfuse::io.
include(CMakePackageConfigHelpers)
install(DIRECTORY semfuse/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/semfuse
        FILES_MATCHING PATTERN "*.hpp")
install(DIRECTORY config/ DESTINATION ${CMAKE_INSTALL_DATADIR}/semfuse/config)
install(EXPORT semfuseTargets NAMESPACE semfuse::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/semfuse)
configure_package_config_file(cmake/semfuseConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/semfuseConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/semfuse)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/semfuseConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/semfuseConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/semfuseConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/semfuse)
