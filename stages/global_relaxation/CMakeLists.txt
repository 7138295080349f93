# Global relaxation: the pose graph (Ceres, SuiteSparse), multiview ICP, and the stage adapter
# (reads pairwise_icp's pairs, relaxes, fits the result to the project's model when it names one,
# writes poses.yaml, poses.conf and model.yaml).
add_library(s2m_global_relaxation global_relaxation_stage.cpp model_fit.cpp multiview_icp.cpp pose_graph.cpp
  relax_options.cpp)
target_link_libraries(s2m_global_relaxation PUBLIC s2m_core s2m_config s2m_preprocess s2m_pairwise_icp Ceres::ceres)

# Timing of the solve on simulated rings with loop closures (not a test: prints numbers).
if(SCAN2MESH_BUILD_BENCHMARKS)
  add_executable(bench_pose_graph ${PROJECT_SOURCE_DIR}/tools/bench_pose_graph.cpp)
  target_link_libraries(bench_pose_graph PRIVATE s2m_global_relaxation)
endif()
