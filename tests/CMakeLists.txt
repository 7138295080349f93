# Tests mirror the source tree: tests/<folder>/<unit>_test.cpp. Each folder's CMakeLists calls
# s2m_add_test(NAME SOURCES... LIBS ...).
function(s2m_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    S2M_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    S2M_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
endfunction()

add_subdirectory(core)
add_subdirectory(config)
add_subdirectory(tools)
add_subdirectory(stages/preprocess)
add_subdirectory(stages/initial_alignment)
add_subdirectory(stages/pairwise_icp)
add_subdirectory(stages/global_relaxation)
add_subdirectory(stages/surface)
add_subdirectory(stages/export)
add_subdirectory(stages/registration)
add_subdirectory(app)
add_subdirectory(report)
add_subdirectory(fuzz)

# cmake --install, then an outside project that does find_package(scan2mesh) (about 30 s).
add_test(NAME install_find_package
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR}
          ${PROJECT_BINARY_DIR}/test-scratch/install)

# The layer table of docs/architecture.md against every project #include.
add_test(NAME layers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers_test.sh ${PROJECT_SOURCE_DIR})
