# Initial (global) alignment of scan pairs: keypoints, FPFH, matching, RANSAC, multistart ICP.
add_library(s2m_align
  fpfh.cpp
  initial_alignment.cpp
  keypoints.cpp
  matching.cpp
  multistart.cpp
  refine.cpp
  sample_consensus.cpp
)
target_link_libraries(s2m_align PUBLIC s2m_core s2m_config PRIVATE FLANN::FLANN OpenMP::OpenMP_CXX)

# The stage adapter (reads the workspace, aligns the candidate pairs, writes pairs.yaml).
add_library(s2m_initial_alignment initial_alignment_stage.cpp)
target_link_libraries(s2m_initial_alignment PUBLIC s2m_align s2m_preprocess)
