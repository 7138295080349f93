# `scan2mesh report`: the page's data and HTML, and the 3D viewer built into the program.
#
# The viewer (viewer/viewer.js) is bundled with three.js into one script at build time: npm installs
# the versions package-lock.json pins, esbuild bundles them, and the script is compiled in as a
# string, so a report opens offline and the program needs no files beside it. Without npm the
# report is written without its 3D view (and says so); SCAN2MESH_REPORT_VIEWER=OFF asks for that.
find_program(SCAN2MESH_NPM npm)
if(SCAN2MESH_NPM)
  option(SCAN2MESH_REPORT_VIEWER "Bundle the report's 3D viewer with three.js from the npm registry" ON)
else()
  option(SCAN2MESH_REPORT_VIEWER "Bundle the report's 3D viewer with three.js from the npm registry" OFF)
endif()

set(viewer_source ${CMAKE_CURRENT_SOURCE_DIR}/viewer)
set(viewer_build ${CMAKE_CURRENT_BINARY_DIR}/viewer)
set(viewer_cpp ${CMAKE_CURRENT_BINARY_DIR}/viewer_script.cpp)
if(SCAN2MESH_REPORT_VIEWER)
  file(MAKE_DIRECTORY ${viewer_build})
  if(NOT SCAN2MESH_NPM)
    message(FATAL_ERROR "SCAN2MESH_REPORT_VIEWER needs npm (Debian package npm), or set it OFF")
  endif()
  add_custom_command(
    OUTPUT ${viewer_build}/node_modules/.package-lock.json
    COMMAND ${CMAKE_COMMAND} -E copy ${viewer_source}/package.json ${viewer_source}/package-lock.json ${viewer_build}
    COMMAND ${SCAN2MESH_NPM} ci --no-audit --no-fund --loglevel=error
    WORKING_DIRECTORY ${viewer_build}
    DEPENDS ${viewer_source}/package.json ${viewer_source}/package-lock.json
    COMMENT "Installing the report viewer's npm packages (three.js, esbuild)")
  add_custom_command(
    OUTPUT ${viewer_build}/viewer.bundle.js
    COMMAND ${CMAKE_COMMAND} -E copy ${viewer_source}/viewer.js ${viewer_build}/viewer.js
    COMMAND ${viewer_build}/node_modules/.bin/esbuild viewer.js --bundle --minify --format=iife
            --legal-comments=inline --log-level=warning --outfile=viewer.bundle.js
    WORKING_DIRECTORY ${viewer_build}
    DEPENDS ${viewer_source}/viewer.js ${viewer_build}/node_modules/.package-lock.json
    COMMENT "Bundling the report viewer")
  add_custom_command(
    OUTPUT ${viewer_cpp}
    COMMAND ${CMAKE_COMMAND} -DINPUT=${viewer_build}/viewer.bundle.js -DOUTPUT=${viewer_cpp}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_script.cmake
    DEPENDS ${viewer_build}/viewer.bundle.js ${CMAKE_CURRENT_SOURCE_DIR}/embed_script.cmake)
else()
  add_custom_command(
    OUTPUT ${viewer_cpp}
    COMMAND ${CMAKE_COMMAND} -DOUTPUT=${viewer_cpp} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_script.cmake
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/embed_script.cmake)
endif()

add_library(s2m_report
  report_data.cpp
  report_html.cpp
  ${viewer_cpp}
)
target_link_libraries(s2m_report PUBLIC s2m_evaluate s2m_engine s2m_preprocess s2m_initial_alignment
  s2m_pairwise_icp s2m_global_relaxation s2m_surface s2m_mesh)
