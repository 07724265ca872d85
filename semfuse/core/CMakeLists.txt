semfuse_add_module(core
  SOURCES allocation.cpp error.cpp logging.cpp label_space.cpp log_prob.cpp point_cloud.cpp simd.cpp prob_image.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS yaml-cpp)
target_compile_definitions(semfuse_core PRIVATE
  SEMFUSE_SOURCE_CONFIG_DIR="${SEMFUSE_CONFIG_DIR}"
  SEMFUSE_INSTALL_CONFIG_DIR="${CMAKE_INSTALL_FULL_DATADIR}/semfuse/config")
