semfuse_add_module(learning
  SOURCES calibration.cpp dataset.cpp train_config.cpp trainer.cpp
  PUBLIC_DEPS semfuse::perception semfuse::eval semfuse::io semfuse::core
  PRIVATE_DEPS ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json yaml-cpp)
