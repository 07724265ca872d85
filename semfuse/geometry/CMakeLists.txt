semfuse_add_module(geometry
  SOURCES se3.cpp trajectory.cpp pinhole_camera.cpp spherical_projection.cpp scan_pose_table.cpp
  PUBLIC_DEPS semfuse::core Eigen3::Eigen)
