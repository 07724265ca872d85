# `import semfuse`: the Python module (pybind11 from Debian), built into build/python/ so that
# PYTHONPATH=build/python finds it, installed into the prefix's dist-packages.
set(PYBIND11_FINDPYTHON ON)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(semfuse_python NO_EXTRAS module.cpp module_workflows.cpp)  # NO_EXTRAS: no LTO, a quicker link
set_target_properties(semfuse_python PROPERTIES OUTPUT_NAME semfuse LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_include_directories(semfuse_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(semfuse_python PRIVATE semfuse::workflows semfuse::pipeline semfuse::eval semfuse::mapping semfuse::io semfuse::core)
semfuse_target_options(semfuse_python)
# Where `make install` puts the module, relative to the prefix (-DSEMFUSE_PYTHON_INSTALL_DIR=
# to change): Debian's Python looks in PREFIX/lib/python3.X/dist-packages for /usr/local and /usr.
if(NOT DEFINED SEMFUSE_PYTHON_INSTALL_DIR)
  set(SEMFUSE_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages")
endif()
install(TARGETS semfuse_python LIBRARY DESTINATION ${SEMFUSE_PYTHON_INSTALL_DIR})
