cmake_minimum_required(VERSION 3.18)
project(scan2mesh VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

option(SCAN2MESH_BUILD_TESTS "Build the unit tests" ON)
option(SCAN2MESH_BUILD_BENCHMARKS "Build the benchmark programs (bench_icp, bench_pose_graph; microbenchmarks when libbenchmark is installed)" ON)
option(S2M_FUZZ "Build only the libFuzzer targets of the file readers (clang; tests/fuzz)" OFF)

# CGAL: keep its own flags from forcing a build type on us.
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)

# A fuzz build is a build of its own (clang, sanitizers): the readers and their fuzz targets only,
# so it needs none of the stage libraries.
if(S2M_FUZZ)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  find_package(yaml-cpp REQUIRED)
  find_package(OpenSSL REQUIRED)
  add_compile_options(-Wall -Wextra)
  enable_testing()
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# The global relaxation stage relies on CHOLMOD: a Ceres built without SuiteSparse is refused here.
find_package(Ceres REQUIRED COMPONENTS SuiteSparse)
find_package(CGAL REQUIRED)
find_package(OpenMesh REQUIRED CONFIG)  # CONFIG: CGAL ships a FindOpenMesh module that fails on Debian
find_package(FLANN REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenMP REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
if(SCAN2MESH_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()

add_compile_options(-Wall -Wextra)
include(GNUInstallDirs)  # before the libraries: their install include paths use it

# AddressSanitizer + UndefinedBehaviorSanitizer over everything (library, tools, tests); for a
# separate build tree: `cmake -B build-asan -DSCAN2MESH_SANITIZE=ON`.
option(SCAN2MESH_SANITIZE "Build with ASan and UBSan" OFF)
if(SCAN2MESH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Program version recorded in the manifest: a stage produced by another version is stale.
set(SCAN2MESH_VERSION_STRING "${PROJECT_VERSION}")
configure_file(pipeline/core/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/scan2mesh/version.h @ONLY)

add_subdirectory(pipeline/core)
add_subdirectory(config)
add_subdirectory(tools/simulator)
add_subdirectory(stages)
add_subdirectory(pipeline/app)
add_subdirectory(pipeline/report)

if(SCAN2MESH_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()
add_subdirectory(tools/config_doc)
add_subdirectory(tools/acceptance)
if(SCAN2MESH_BUILD_BENCHMARKS)
  add_subdirectory(tools/microbench)
endif()

# Installation: the programs, the stage libraries with their headers (under include/scan2mesh,
# the source layout kept), and a CMake package so that another project can
# find_package(scan2mesh) and link scan2mesh::s2m_<library>.
include(CMakePackageConfigHelpers)
set(S2M_INSTALLED_LIBRARIES s2m_core s2m_mesh s2m_config s2m_engine s2m_evaluate s2m_report s2m_app s2m_preprocess
  s2m_initial_alignment s2m_pairwise_icp s2m_global_relaxation s2m_surface s2m_export)
install(TARGETS scan2mesh scan2mesh-sim ${S2M_INSTALLED_LIBRARIES} EXPORT scan2meshTargets
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY pipeline config stages DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/scan2mesh
  FILES_MATCHING PATTERN "*.h")
install(FILES ${PROJECT_BINARY_DIR}/generated/scan2mesh/version.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/scan2mesh/scan2mesh)
set(S2M_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/scan2mesh)
install(EXPORT scan2meshTargets NAMESPACE scan2mesh:: DESTINATION ${S2M_CMAKE_DIR})
configure_package_config_file(cmake/scan2meshConfig.cmake.in ${PROJECT_BINARY_DIR}/scan2meshConfig.cmake
  INSTALL_DESTINATION ${S2M_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/scan2meshConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/scan2meshConfig.cmake ${PROJECT_BINARY_DIR}/scan2meshConfigVersion.cmake
  cmake/FindFLANN.cmake DESTINATION ${S2M_CMAKE_DIR})
