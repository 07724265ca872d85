# A project outside the semfuse tree that uses the installed package, as a user would.
cmake_minimum_required(VERSION 3.25)
project(semfuse_consumer LANGUAGES CXX)
find_package(semfuse 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE semfuse::mapping semfuse::fusion semfuse::io semfuse::geometry semfuse::core)
