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
