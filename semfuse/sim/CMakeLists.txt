semfuse_add_module(sim
  SOURCES world.cpp mesh.cpp world_gen.cpp raycaster.cpp lidar_sim.cpp camera_sim.cpp
          trajectory_gen.cpp ground_truth.cpp error_models.cpp simulation.cpp
  PUBLIC_DEPS semfuse::perception semfuse::io semfuse::geometry semfuse::core opencv_core
  PRIVATE_DEPS embree TBB::tbb yaml-cpp opencv_imgproc tsl::robin_map)
