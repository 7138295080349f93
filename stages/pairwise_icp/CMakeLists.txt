# Pairwise ICP: the algorithms (degeneracy, icp::align on the ICP core in pipeline/core) and the stage
# adapter (reads the initial pairs, runs icp::align per pair, writes pairs.yaml).
add_library(s2m_pairwise_icp
  degeneracy.cpp
  icp.cpp
  icp_options.cpp
  pairwise_icp_stage.cpp
)
target_link_libraries(s2m_pairwise_icp PUBLIC s2m_core s2m_mesh s2m_config s2m_preprocess s2m_initial_alignment)

# Timing of one point-to-plane iteration against raw 1-NN queries (not a test: prints numbers).
if(SCAN2MESH_BUILD_BENCHMARKS)
  add_executable(bench_icp ${PROJECT_SOURCE_DIR}/tools/bench_icp.cpp)
  target_link_libraries(bench_icp PRIVATE s2m_pairwise_icp)
endif()
