add_library(s2m_preprocess
  preprocess.cpp
  preprocess_options.cpp
  preprocess_stage.cpp
)
# Neighbour search goes through s2m_core's KdTree; OpenMP comes with s2m_core.
target_link_libraries(s2m_preprocess PUBLIC s2m_config s2m_core)
