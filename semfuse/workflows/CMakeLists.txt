semfuse_add_module(workflows
  SOURCES run_and_evaluate.cpp view.cpp bag_io.cpp label_propagation.cpp simulate.cpp lidar_stats.cpp lidar_network.cpp labelprop_experiment.cpp real_data.cpp evaluate_sequence.cpp fuse_scan.cpp file_info.cpp pictures.cpp demo.cpp soak.cpp
  PUBLIC_DEPS semfuse::pipeline semfuse::learning semfuse::labelprop semfuse::eval semfuse::mapping semfuse::perception semfuse::sim
              semfuse::io semfuse::core
  PRIVATE_DEPS TBB::tbb nlohmann_json::nlohmann_json yaml-cpp opencv_imgcodecs)
