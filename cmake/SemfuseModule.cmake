# Compile options shared by every semfuse target (libraries, apps, tests, benchmarks).
function(semfuse_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  # The 8-lane vector helpers (core/fast_math.hpp) are forced inline into AVX2 kernels and
  # never cross a call boundary, so the compilers' note on the AVX vector-argument ABI is moot.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" OR CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    target_compile_options(${target} PRIVATE -Wno-psabi)
  endif()
  if(SEMFUSE_ARCH)
    target_compile_options(${target} PRIVATE -march=${SEMFUSE_ARCH})
  endif()
  if(SEMFUSE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(SEMFUSE_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined
                           -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
  if(SEMFUSE_TSAN)
    target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=thread)
  endif()
  if(SEMFUSE_FUZZ)  # coverage for libFuzzer in the libraries; the targets link its main
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()

# semfuse_add_module(NAME SOURCES a.cpp ... PUBLIC_DEPS ... PRIVATE_DEPS ...)
# One library a module, aliased semfuse::NAME, installed and exported.
function(semfuse_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(semfuse_${name} ${ARG_SOURCES})
  add_library(semfuse::${name} ALIAS semfuse_${name})
  set_target_properties(semfuse_${name} PROPERTIES EXPORT_NAME ${name}
                        OUTPUT_NAME semfuse_${name})
  target_include_directories(semfuse_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(semfuse_${name} PUBLIC cxx_std_17)
  target_link_libraries(semfuse_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  semfuse_target_options(semfuse_${name})
  install(TARGETS semfuse_${name} EXPORT semfuseTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()
