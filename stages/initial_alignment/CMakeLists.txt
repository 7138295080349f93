# Initial (global) alignment of scan pairs: keypoints, FPFH, matching, RANSAC, multistart ICP,
# and the stage adapter (reads the workspace, aligns the candidate pairs, writes pairs.yaml).
add_library(s2m_initial_alignment
  feature_file.cpp
  fpfh.cpp
  initial_alignment.cpp
  initial_alignment_options.cpp
  initial_alignment_stage.cpp
  keypoints.cpp
  matching.cpp
  multistart.cpp
  refine.cpp
  sample_consensus.cpp
)
target_link_libraries(s2m_initial_alignment PUBLIC s2m_core s2m_config s2m_preprocess
  PRIVATE FLANN::FLANN OpenMP::OpenMP_CXX)
