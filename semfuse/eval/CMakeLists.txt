# The viewer's page and three.js (viewer/, npm) are embedded into the library.
set(SEMFUSE_VIEWER_DIR ${PROJECT_SOURCE_DIR}/viewer)
set(viewer_files ${SEMFUSE_VIEWER_DIR}/index.html ${SEMFUSE_VIEWER_DIR}/viewer.js)
if(EXISTS ${SEMFUSE_VIEWER_DIR}/node_modules/three/build/three.min.js)
  set(SEMFUSE_HAVE_THREE_JS 1)
  list(APPEND viewer_files ${SEMFUSE_VIEWER_DIR}/node_modules/three/build/three.min.js
       ${SEMFUSE_VIEWER_DIR}/node_modules/three/LICENSE)
else()
  set(SEMFUSE_HAVE_THREE_JS 0)
  message(WARNING "viewer/node_modules/three is missing (run scripts/install-npm-deps.sh and configure again): "
                  "semfuse view and the reports' 3D view will say so instead of writing a page")
endif()
configure_file(viewer_assets.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp @ONLY)
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp PROPERTIES OBJECT_DEPENDS "${viewer_files}")

semfuse_add_module(eval
  SOURCES confusion_matrix.cpp pictures.cpp error_model_eval.cpp report.cpp map_eval.cpp point_scores.cpp viewer.cpp
          ${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp
  PUBLIC_DEPS semfuse::mapping semfuse::sim semfuse::io semfuse::core opencv_core
  PRIVATE_DEPS opencv_imgproc nlohmann_json::nlohmann_json)
target_compile_definitions(semfuse_eval PRIVATE SEMFUSE_HAVE_THREE_JS=${SEMFUSE_HAVE_THREE_JS})
