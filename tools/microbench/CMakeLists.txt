# Google Benchmark microbenchmarks of the hot kernels (docs/benchmarks.md, "Microbenchmarks").
# Optional: without Google Benchmark installed nothing is built and configure goes on.
find_package(benchmark CONFIG QUIET)
if(NOT benchmark_FOUND)
  message(STATUS "Google Benchmark not found: scan2mesh-microbench is not built (apt install libbenchmark-dev)")
  return()
endif()

add_executable(scan2mesh-microbench microbench.cpp)
target_link_libraries(scan2mesh-microbench PRIVATE
  s2m_core s2m_preprocess s2m_initial_alignment s2m_pairwise_icp s2m_global_relaxation s2m_surface benchmark::benchmark)
# The dataset lookup of tests/test_support.h (SCAN2MESH_DATA, else ../shared/datasets).
target_compile_definitions(scan2mesh-microbench PRIVATE
  S2M_SOURCE_DIR="${PROJECT_SOURCE_DIR}" S2M_BINARY_DIR="${PROJECT_BINARY_DIR}")
