semfuse_add_module(eval
  SOURCES confusion_matrix.cpp pictures.cpp error_model_eval.cpp report.cpp map_eval.cpp point_scores.cpp
  PUBLIC_DEPS semfuse::mapping semfuse::sim semfuse::io semfuse::core opencv_core
  PRIVATE_DEPS opencv_imgproc nlohmann_json::nlohmann_json)
